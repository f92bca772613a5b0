"""Bad files and outputs at every entry script: one line ``prog: error: ...`` on stderr, exit 2.

Each case runs the installed script as a user would, with a binary, non-UTF-8, too deeply nested,
over-long-number, missing or special input, or an output that cannot be created (a file stands where
the directory should be: the tests run as root, so permissions cannot make a path unwritable). The
hostile goals are the two of issue 10.
"""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import pytest

from .conftest import REPO, ros_env, script

SEED4 = REPO / "config" / "scenarios" / "seed_4.yaml"
LINE1 = REPO / "config" / "scenarios" / "line_1.yaml"


@pytest.fixture(scope="module")
def bad(tmp_path_factory: pytest.TempPathFactory) -> Path:
    d = tmp_path_factory.mktemp("bad")
    rng = bytes(range(256)) * 8
    (d / "binary.yaml").write_bytes(b"\x00\x01\xfe" + rng)
    (d / "latin1.yaml").write_bytes(b"name: caf\xe9\n")
    (d / "deep.yaml").write_bytes(b"[" * 100000)
    (d / "bignum.yaml").write_bytes(b"d_min: 1" + b"0" * 5000 + b"\n")
    (d / "afile").write_bytes(b"x")
    (d / "junk.mcap").write_bytes(rng)
    (d / "meta.mcap").mkdir()
    (d / "meta.mcap" / "metadata.yaml").write_bytes(b"\xff\xfe" + rng)
    (d / "dir.yaml").mkdir()
    return d


def cases(d: Path) -> list[tuple[str, list[str], str]]:
    """(script, arguments, text the error must contain)."""
    return [
        (
            "formation-sim",
            [f"{d}/binary.yaml", "--out", f"{d}/o"],
            "not a text file (binary data, or not UTF-8)",
        ),
        ("formation-sim", [f"{d}/latin1.yaml", "--out", f"{d}/o"], "not a text file"),
        ("formation-sim", [f"{d}/deep.yaml", "--out", f"{d}/o"], "nests values too deeply"),
        ("formation-sim", [f"{d}/bignum.yaml", "--out", f"{d}/o"], "4300 digits"),
        ("formation-sim", [f"{d}/dir.yaml", "--out", f"{d}/o"], "is a directory"),
        ("formation-sim", [f"{d}/missing.yaml", "--out", f"{d}/o"], "No such file"),
        ("formation-sim", [str(LINE1), "--out", f"{d}/afile/sub", "--quiet"], "cannot write into the output"),
        (
            "formation-bench",
            ["--robots", "1", "--obstacles", "1", "--json", f"{d}/afile/b.json"],
            "cannot write",
        ),
        (
            "formation-planner",
            ["--ros-args", "-p", f"scenario_file:={d}/binary.yaml"],
            "not a text file (binary data, or not UTF-8)",
        ),
        ("formation-planner", ["--ros-args", "--params-file", f"{d}/latin1.yaml"], "--params-file: "),
        ("formation-planner", ["--ros-args", "--params-file", f"{d}/missing.yaml"], "No such file"),
        ("formation-planner", ["--ros-args", "-r", "bad"], "bad ROS arguments: Couldn't parse remap rule"),
        ("formation-sim-node", ["--ros-args", "--params-file", f"{d}/binary.yaml"], "--params-file: "),
        ("jetbot-driver", ["--ros-args", "--params-file", f"{d}/deep.yaml"], "nests values too deeply"),
        ("formation-goal", ["--json", "[" * 1000], "1000 levels deep"),
        ("formation-goal", ["--json", '{"id": ' + "9" * 5000 + "}"], "5000 characters long"),
        ("formation-goal", ["--json", '{"shape": "line", "centre": [0, 0], "shape": "V"}'], "duplicate key"),
        ("formation-goal", ["--scenario", f"{d}/bignum.yaml"], "4300 digits"),
        (
            "formation-record",
            ["--out", f"{d}/afile/run.mcap", "--duration", "1"],
            "is a file, not a directory",
        ),
        ("formation-record", ["--out", f"{d}/r.mcap", "--scenario", f"{d}/latin1.yaml"], "not UTF-8"),
        ("formation-replay", [f"{d}/junk.mcap"], "cannot read"),
        ("formation-replay", [f"{d}/meta.mcap"], "cannot read"),
        ("formation-replay", [f"{d}/missing.mcap"], "no recording at"),
        (
            "formation-demo",
            ["--scenario", f"{d}/binary.yaml", "--out", f"{d}/demo"],
            "not a text file (binary data, or not UTF-8)",
        ),
        ("formation-demo", ["--scenario", str(SEED4), "--out", f"{d}/afile/demo"], "cannot write into"),
    ]


@pytest.mark.ros
def test_every_entry_script_reports_bad_input_in_one_line_with_exit_2(bad: Path):
    failures = []
    for prog, args, reason in cases(bad):
        r = subprocess.run(
            [script(prog), *args],
            capture_output=True,
            text=True,
            timeout=120,
            env=ros_env(),
            cwd=REPO,
            stdin=subprocess.DEVNULL,
        )
        lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
        ok = (
            r.returncode == 2
            and len(lines) == 1
            and lines[0].startswith(f"{prog}: error: ")
            and reason in lines[0]
            and "Traceback" not in r.stdout + r.stderr
        )
        if not ok:
            failures.append(
                f"{prog} {' '.join(a[:40] for a in args)}: exit {r.returncode}, stderr {r.stderr[-600:]!r}"
            )
    assert not failures, "\n".join(failures)
    assert not os.path.exists(bad / "o"), "formation-sim created an output for an input it refused"
