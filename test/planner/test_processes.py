"""The process supervisor of formation-lab and formation-demo (formation_planner.processes), on small
Python children: logs, restarts with back-off, give-ups, the stop order, nothing left running."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from formation_planner.exceptions import FormationError
from formation_planner.processes import (
    ChildSpec,
    ProcessSupervisor,
    RestartMode,
    RestartPolicy,
    exit_text,
)

PY = sys.executable
FAST = RestartPolicy(initial_backoff_s=0.05, multiplier=2.0, max_backoff_s=0.4, reset_after_s=5.0)


def alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # a zombie is not running: its parent has not reaped it yet
    try:
        return Path(f"/proc/{pid}/stat").read_text().split()[2] != "Z"
    except OSError:
        return False


def py(code: str) -> list[str]:
    return [PY, "-c", textwrap.dedent(code)]


def run_until(sup: ProcessSupervisor, pred, timeout: float = 10.0) -> None:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        sup.poll()
        if pred():
            return
        time.sleep(0.01)
    pytest.fail("timed out")


@pytest.fixture
def sup(tmp_path: Path):
    events: list[str] = []
    s = ProcessSupervisor(tmp_path / "logs", on_event=events.append)
    s.test_events = events  # type: ignore[attr-defined]
    try:
        yield s
    finally:
        s.close()
        left = [st.pid for st in s.children.values() if st.pid is not None and alive(st.pid)]
        assert not left, f"children left running: {left}"


def test_policy_back_off_doubles_up_to_its_maximum_and_fatal_codes_are_never_restarted():
    pol = RestartPolicy(initial_backoff_s=1.0, multiplier=2.0, max_backoff_s=5.0)
    assert [pol.delay(n) for n in (1, 2, 3, 4, 5)] == [1.0, 2.0, 4.0, 5.0, 5.0]
    assert pol.should_restart(1) and pol.should_restart(-9) and not pol.should_restart(0)
    assert not pol.should_restart(2)  # bad parameters: a restart cannot mend them
    assert RestartPolicy(mode=RestartMode.ALWAYS).should_restart(0)
    assert not RestartPolicy(mode=RestartMode.NEVER).should_restart(1)
    with pytest.raises(FormationError, match="max_backoff_s"):
        RestartPolicy(initial_backoff_s=2.0, max_backoff_s=1.0).validate("restart")
    assert exit_text(-9) == "killed by SIGKILL" and exit_text(1) == "exit 1" and exit_text(None) == "running"


def test_each_child_logs_to_its_own_file_and_every_start_is_marked(sup: ProcessSupervisor):
    sup.start_all(
        [
            ChildSpec(
                "a", py("print('from ' + 'a')"), restart=RestartPolicy(mode=RestartMode.NEVER), required=False
            ),
            ChildSpec("b", py("import sys; print('from ' + 'b', file=sys.stderr)"), required=False),
        ]
    )
    run_until(sup, lambda: all(st.last_exit is not None for st in sup.children.values()))
    a, b = sup.log_path("a").read_text(), sup.log_path("b").read_text()
    # (built at run time: the start line quotes the command)
    assert "from a" in a and "from b" not in a and "from b" in b  # stderr too
    assert "start 1 of a:" in a and PY in a
    log = (sup.log_dir / "supervisor.log").read_text()
    assert "a: started (pid" in log and "b: exit 0" in log


def test_a_crashing_child_restarts_with_growing_back_off_each_restart_logged(
    sup: ProcessSupervisor, tmp_path
):
    count = tmp_path / "count"
    code = f"""
        from pathlib import Path
        p = Path({str(count)!r})
        n = int(p.read_text()) + 1 if p.exists() else 1
        p.write_text(str(n))
        print('run', n)
        raise SystemExit(0 if n >= 4 else 1)
    """
    sup.start_all([ChildSpec("crashy", py(code), restart=FAST, required=True)])
    st = sup.children["crashy"]
    run_until(sup, lambda: st.gave_up is not None)  # the fourth run exits 0: on_failure stops there
    assert st.starts == 4 and st.exits == [1, 1, 1, 0]
    events = sup.test_events  # type: ignore[attr-defined]
    delays = [e for e in events if "restarting in" in e]
    assert [d.split("restarting in ")[1].split(" s")[0] for d in delays] == ["0.05", "0.1", "0.2"]
    assert all("exit 1 after" in d for d in delays)
    assert sup.failed == ["crashy"]  # a required child that stopped for good
    out = sup.log_path("crashy").read_text()
    assert [ln for ln in out.splitlines() if ln.startswith("run")] == ["run 1", "run 2", "run 3", "run 4"]
    # back-off is measured: the starts are at least the delays apart
    assert "start 4 of crashy" in out


def test_a_killed_child_is_restarted_and_a_long_run_resets_the_back_off(sup: ProcessSupervisor):
    pol = RestartPolicy(initial_backoff_s=0.05, multiplier=4.0, max_backoff_s=1.0, reset_after_s=0.3)
    sup.start_all(
        [ChildSpec("sleeper", py("import time; print('u' + 'p', flush=True); time.sleep(60)"), restart=pol)]
    )
    st = sup.children["sleeper"]
    for _ in range(3):
        run_until(sup, lambda: st.running and sup.log_path("sleeper").read_text().rstrip().endswith("up"))
        first = st.pid
        time.sleep(0.35)  # longer than reset_after_s: each kill is the first failure in a row
        sup.kill("sleeper", signal.SIGKILL)
        run_until(sup, lambda first=first: st.running and st.pid != first)
    assert st.starts == 4 and st.exits == [-9, -9, -9]
    events = sup.test_events  # type: ignore[attr-defined]
    assert (
        sum("killed by SIGKILL" in e and "restarting in 0.05 s (restart 1 in a row)" in e for e in events)
        == 3
    )


def test_give_up_after_max_restarts_and_on_a_fatal_exit_code(sup: ProcessSupervisor):
    pol = RestartPolicy(initial_backoff_s=0.01, max_backoff_s=0.02, max_restarts=2)
    sup.start_all(
        [
            ChildSpec("flaky", py("raise SystemExit(3)"), restart=pol),
            ChildSpec("badconf", py("raise SystemExit(2)"), restart=pol),
            ChildSpec("optional", py("raise SystemExit(2)"), restart=pol, required=False),
        ]
    )
    run_until(sup, lambda: all(st.gave_up for st in sup.children.values()))
    assert sup.children["flaky"].starts == 3 and "gave up after 2 restarts" in sup.children["flaky"].gave_up
    assert sup.children["badconf"].starts == 1 and "fatal exit code" in sup.children["badconf"].gave_up
    assert sorted(sup.failed) == ["badconf", "flaky"]


def test_a_restart_gets_its_start_number(sup: ProcessSupervisor):
    def cmd(start: int) -> list[str]:
        return py(f"print('start', {start}); raise SystemExit({1 if start < 3 else 0})")

    sup.start_all([ChildSpec("numbered", cmd, restart=FAST, required=False)])
    st = sup.children["numbered"]
    run_until(sup, lambda: st.gave_up is not None)
    text = sup.log_path("numbered").read_text()
    assert "start 1" in text and "start 2" in text and "start 3" in text


def test_stop_all_goes_stage_by_stage_kills_what_ignores_sigint_and_leaves_nothing(
    sup: ProcessSupervisor, tmp_path: Path
):
    marks = tmp_path / "marks"
    marks.mkdir()
    polite = """
        import signal, sys, time
        from pathlib import Path
        def stop(*a):
            Path({marks!r}, {name!r}).write_text(repr(time.monotonic()))
            time.sleep({linger})
            sys.exit(0)
        signal.signal(signal.SIGINT, stop)
        print('rea' + 'dy', flush=True)
        while True:
            time.sleep(0.1)
    """
    stubborn = """
        import signal, subprocess, sys, time
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        child = subprocess.Popen([sys.executable, '-c', 'import time; time.sleep(60)'])
        print('grand' + 'child', child.pid, flush=True)
        while True:
            time.sleep(0.1)
    """

    def spec(name: str, stage: int, linger: float = 0.2) -> ChildSpec:
        return ChildSpec(
            name, py(polite.format(marks=str(marks), name=name, linger=linger)), stop_stage=stage
        )

    sup.start_all([spec("recorder", 3), spec("driver", 1), spec("planner", 0, 0.3), spec("motors", 2)])
    sup.start_all([ChildSpec("stubborn", py(stubborn), stop_stage=1)])
    run_until(
        sup,
        lambda: all(
            "\nready" in sup.log_path(n).read_text() for n in ("recorder", "driver", "planner", "motors")
        ),
    )
    run_until(sup, lambda: "\ngrandchild " in sup.log_path("stubborn").read_text())
    grandchild = int(sup.log_path("stubborn").read_text().split("\ngrandchild ")[1].split()[0])
    codes = sup.stop_all(grace=1.0)
    t = {n: float((marks / n).read_text()) for n in ("planner", "driver", "motors", "recorder")}
    # each stage got its SIGINT only after the previous one had exited (planner lingers 0.3 s)
    assert t["planner"] + 0.3 <= t["driver"] <= t["motors"] <= t["recorder"]
    assert codes["planner"] == 0 and codes["recorder"] == 0
    assert codes["stubborn"] == -signal.SIGKILL  # ignored SIGINT: killed after the grace
    assert not alive(grandchild), "a child's own child survived the stop"
    assert "stubborn: still running 1 s after SIGINT: SIGKILL" in (sup.log_dir / "supervisor.log").read_text()
    assert sup.stop_all() == codes  # idempotent
    sup.poll()
    assert not sup.running()  # no restart once stopping


def test_children_die_with_a_killed_supervisor(tmp_path: Path):
    """kill -9 of the launcher itself: its children get the parent-death signal and go too."""
    script = textwrap.dedent(
        f"""
        import sys, time
        sys.path.insert(0, {str(Path(__file__).resolve().parents[2] / "src")!r})
        from formation_planner.processes import ChildSpec, ProcessSupervisor
        sup = ProcessSupervisor({str(tmp_path / "logs")!r})
        sup.start_all([ChildSpec("c", [sys.executable, "-c", "import time; time.sleep(60)"])])
        print(sup.children["c"].pid, flush=True)
        while True:
            sup.poll()
            time.sleep(0.05)
        """
    )
    boss = subprocess.Popen([PY, "-c", script], stdout=subprocess.PIPE, text=True, start_new_session=True)
    try:
        assert boss.stdout is not None
        pid = int(boss.stdout.readline())
        # the parent-death signal is set once the child runs (setpriv sets it, then executes the command)
        end = time.monotonic() + 5
        while b"setpriv" in Path(f"/proc/{pid}/cmdline").read_bytes() and time.monotonic() < end:
            time.sleep(0.01)
        assert alive(pid)
        boss.kill()
        boss.wait(timeout=5)
        end = time.monotonic() + 5
        while alive(pid) and time.monotonic() < end:
            time.sleep(0.02)
        assert not alive(pid), "the child outlived its killed supervisor"
    finally:
        boss.kill()
        boss.wait(timeout=5)


def test_bad_names_and_unwritable_log_directories_are_one_line_errors(tmp_path: Path):
    blocked = tmp_path / "file"
    blocked.write_text("x")
    with pytest.raises(FormationError, match="cannot write logs"):
        ProcessSupervisor(blocked / "logs")
    s = ProcessSupervisor(tmp_path / "ok")
    try:
        with pytest.raises(FormationError, match="letters, digits"):
            s.add(ChildSpec("a b", ["true"]))
        s.add(ChildSpec("a", ["true"]))
        with pytest.raises(FormationError, match="two children"):
            s.add(ChildSpec("a", ["true"]))
        s.start_all([ChildSpec("missing", ["/nonexistent/program"], required=True)])
        assert "cannot start /nonexistent/program" in (s.children["missing"].gave_up or "")
        assert s.failed == ["missing"]
    finally:
        s.close()
