#!/usr/bin/env bash
# Re-creates test/data/replay_poses.mcap: three seconds of the seed_4 robots' poses, recorded by
# formation-record from the simulated lab (formation-sim-node, formation-planner, three jetbot-drivers)
# five seconds after the scenario's goal was sent. Run from the repository root with .venv set up.
set -euo pipefail
B=.venv/bin
OUT=test/data/replay_poses.mcap
export ROS_DOMAIN_ID=$(( $$ % 90 + 5 )) ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
rm -rf "$OUT"
pids=()
cleanup() { for p in "${pids[@]}"; do kill -INT -- "-$p" 2>/dev/null || true; done; sleep 2; }
trap cleanup EXIT
setsid $B/formation-sim-node > /dev/null 2>&1 & pids+=($!)
setsid $B/formation-planner > /dev/null 2>&1 & pids+=($!)
for i in 1 2 3; do setsid $B/jetbot-driver --ros-args -r __ns:=/jetbot$i > /dev/null 2>&1 & pids+=($!); done
sleep 4
$B/formation-goal --scenario config/scenarios/seed_4.yaml
sleep 5
$B/formation-record --out "$OUT" --topics /jetbot1/pose /jetbot2/pose /jetbot3/pose --duration 3
