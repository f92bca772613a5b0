"""Hostile configuration input: scenario files, settings mappings and ROS parameter files, fuzzed.

Every config entry point must answer any file or mapping with a result or a ``ScenarioError`` whose
message is one line naming the file or key (the entry scripts print it as ``prog: error: ...`` and exit
2): never a ``UnicodeDecodeError``, ``RecursionError`` or ``ValueError`` from the parsers, and never a
hang on a small file that expands to billions of values.
"""

from __future__ import annotations

import copy
import os
from pathlib import Path

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from formation_msgs_py.runtime import params_file_error
from formation_planner.config import MAX_CONFIG_BYTES, MAX_CONFIG_DEPTH, MAX_CONFIG_VALUES, from_mapping
from formation_planner.exceptions import ScenarioError
from formation_planner.ros.settings import REPO_ROOT, PlannerNodeSettings, SimNodeSettings
from formation_planner.scenario import Scenario, load_scenario, scenario_from_dict
from formation_planner.settings import PlannerSettings, SimSettings
from jetbot_driver.settings import DriverSettings

FUZZ = settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
SEED4 = REPO_ROOT / "config" / "scenarios" / "seed_4.yaml"
SEED4_DICT = yaml.safe_load(SEED4.read_text())


def one_line_error(ex: BaseException) -> str:
    msg = str(ex)
    assert msg and "\n" not in msg and len(msg) < 1000, msg[:300]
    return msg


def load(path: Path) -> Scenario | ScenarioError:
    try:
        return load_scenario(path)
    except ScenarioError as ex:  # the only exception allowed
        one_line_error(ex)
        return ex


# -- named files -----------------------------------------------------------------------------------


def write(tmp_path: Path, name: str, data: bytes) -> Path:
    p = tmp_path / name
    p.write_bytes(data)
    return p


@pytest.mark.parametrize(
    ("data", "reason"),
    [
        (b"name: caf\xe9\n", "not a text file (binary data, or not UTF-8)"),
        (b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR", "not a text file"),
        (b"name: x\x00y\n", "not a text file (binary data, or not UTF-8)"),
        (b"[" * 100000, "nests values too deeply"),
        (b"d_min: 1" + b"0" * 5000 + b"\n", "Exceeds the limit (4300 digits)"),
        (b"name: [unclosed\n", "is not valid YAML"),
        (b"- 1\n- 2\n", "the top level must be a mapping"),
        (b"x:\n" + b"".join(b"  " * k + b"- \n" for k in range(1, 80)), "levels deep"),
    ],
)
def test_bad_scenario_files_are_one_line_errors(tmp_path, data, reason):
    ex = load(write(tmp_path, "bad.yaml", data))
    assert isinstance(ex, ScenarioError) and reason in str(ex), str(ex)[:200]
    assert str(tmp_path / "bad.yaml") in str(ex)


def test_an_alias_bomb_is_refused_quickly(tmp_path):
    lines = ["robots:", "  - &a0 [x, x, x, x, x, x, x, x, x, x]"]
    lines += [f"  - &a{i} [" + ", ".join([f"*a{i - 1}"] * 10) + "]" for i in range(1, 12)]
    lines += ["name: seed", "arena: {x: [-1, 1], y: *a11}"]  # 10**12 values once expanded
    ex = load(write(tmp_path, "bomb.yaml", "\n".join(lines).encode()))
    assert isinstance(ex, ScenarioError) and f"more than {MAX_CONFIG_VALUES} values" in str(ex)


def test_missing_directory_special_and_oversized_files(tmp_path):
    cases = {
        tmp_path / "missing.yaml": "No such file or directory",
        tmp_path: "is a directory",
        write(tmp_path, "afile", b"x") / "below.yaml": "Not a directory",
    }
    fifo = tmp_path / "fifo.yaml"
    os.mkfifo(fifo)  # opening it would block forever
    cases[fifo] = "not a regular file"
    big = tmp_path / "big.yaml"
    with big.open("wb") as f:
        f.truncate(MAX_CONFIG_BYTES + 1)
    cases[big] = f"more than {MAX_CONFIG_BYTES}"
    for path, reason in cases.items():
        ex = load(path)
        assert isinstance(ex, ScenarioError) and reason in str(ex) and "cannot read" in str(ex), str(ex)


def test_every_shipped_config_file_still_loads():
    for p in sorted((REPO_ROOT / "config" / "scenarios").rglob("*.yaml")):
        assert isinstance(load_scenario(p), Scenario)
    for p in sorted((REPO_ROOT / "config").rglob("*.yaml")):
        assert params_file_error(["--params-file", str(p)]) is None, p


def test_ros_parameter_files_are_checked_before_rcl(tmp_path):
    bad = write(tmp_path, "p.yaml", b"\xff\xfe/**:\n")
    assert "--params-file: " in (params_file_error(["--ros-args", "--params-file", str(bad)]) or "")
    assert "No such file" in (params_file_error(["--params-file", str(tmp_path / "none.yaml")]) or "")
    assert params_file_error(["--ros-args", "--params-file"]) == "--params-file needs a file name"
    assert params_file_error(["--ros-args", "-p", "a:=1"]) is None


# -- properties -------------------------------------------------------------------------------------


@FUZZ
@given(st.binary(max_size=400))
def test_any_bytes_as_a_scenario_file_are_a_scenario_or_an_error(tmp_path_factory, data):
    p = tmp_path_factory.mktemp("fuzz") / "s.yaml"
    p.write_bytes(data)
    load(p)
    err = params_file_error(["--params-file", str(p)])
    assert err is None or "\n" not in err


yaml_scalar = (
    st.none()
    | st.booleans()
    | st.integers()
    | st.floats()
    | st.text(max_size=12)
    | st.sampled_from(["jetbot1", "milp", "ccilq", "triangle", "", ".nan", "1e999"])
)
yaml_value = st.recursive(
    yaml_scalar,
    lambda c: st.lists(c, max_size=4) | st.dictionaries(st.text(max_size=8), c, max_size=4),
    max_leaves=25,
)


@FUZZ
@given(yaml_value)
def test_any_yaml_document_is_a_scenario_or_an_error(tmp_path_factory, value):
    p = tmp_path_factory.mktemp("fuzz") / "s.yaml"
    p.write_text(yaml.safe_dump(value, allow_unicode=True))
    load(p)


def _paths(d: object, prefix: tuple[object, ...] = ()) -> list[tuple[object, ...]]:
    out: list[tuple[object, ...]] = [prefix] if prefix else []
    if isinstance(d, dict):
        for k, v in d.items():
            out += _paths(v, (*prefix, k))
    elif isinstance(d, list):
        for i, v in enumerate(d):
            out += _paths(v, (*prefix, i))
    return out


SEED4_PATHS = _paths(SEED4_DICT)


@FUZZ
@given(st.lists(st.tuples(st.sampled_from(SEED4_PATHS), yaml_value), min_size=1, max_size=3))
def test_the_seed_scenario_with_values_replaced_is_a_scenario_or_an_error(edits):
    d = copy.deepcopy(SEED4_DICT)
    for path, value in edits:
        node = d
        try:
            for k in path[:-1]:
                node = node[k]
            node[path[-1]] = value
        except (KeyError, IndexError, TypeError):
            continue  # an earlier edit replaced the parent
    try:
        scen = scenario_from_dict(d)
    except ScenarioError as ex:
        one_line_error(ex)
        return
    assert scen.d_min >= 2 * max(r.radius for r in scen.robots) - 1e-12


settings_classes = st.sampled_from(
    [PlannerNodeSettings, SimNodeSettings, DriverSettings, PlannerSettings, SimSettings]
)


@FUZZ
@given(
    settings_classes,
    st.dictionaries(
        st.text(max_size=20) | st.sampled_from(["limits", "gains", "rate_hz"]), yaml_value, max_size=4
    ),
)
def test_any_settings_mapping_is_settings_or_an_error(cls, mapping):
    try:
        obj = from_mapping(cls, mapping, "parameters")
    except ScenarioError as ex:
        one_line_error(ex)
        return
    assert isinstance(obj, cls)


def test_depth_bound_is_exact(tmp_path):
    ok = "a: " + "[" * (MAX_CONFIG_DEPTH - 1) + "]" * (MAX_CONFIG_DEPTH - 1)
    deep = "a: " + "[" * MAX_CONFIG_DEPTH + "]" * MAX_CONFIG_DEPTH
    assert "unknown key" in str(load(write(tmp_path, "ok.yaml", ok.encode())))
    assert "levels deep" in str(load(write(tmp_path, "deep.yaml", deep.encode())))
