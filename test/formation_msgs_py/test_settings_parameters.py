"""Which parameters are live and how a set of them is validated (formation_msgs_py.runtime, no ROS)."""

from __future__ import annotations

import pytest

from formation_msgs_py.runtime import SettingsParameters, settings_parameters
from formation_planner.ros.planner_node import LIVE_PARAMETERS as PLANNER_LIVE
from formation_planner.ros.settings import PlannerNodeSettings, SimNodeSettings
from jetbot_driver.motors_node import LIVE_PARAMETERS as MOTORS_LIVE
from jetbot_driver.node import LIVE_PARAMETERS as DRIVER_LIVE
from jetbot_driver.settings import DriverSettings, MotorsNodeSettings


def started(cls, live):
    p = SettingsParameters(cls, live, "node")
    p.start({k: v for k, (v, _) in settings_parameters(cls).items()})
    return p


def test_a_nested_name_makes_all_of_its_fields_live_and_the_rest_stays_read_only():
    p = started(DriverSettings, ("gains", "limits.v_max"))
    gains = {k for k in settings_parameters(DriverSettings) if k.startswith("gains.")}
    assert len(gains) == 9 and p.live == gains | {"limits.v_max"}
    assert p.read_only("limits.omega_max") and p.read_only("control_rate_hz")


def test_a_live_set_gives_new_settings_and_a_bad_value_is_refused_naming_parameter_and_value():
    p = started(DriverSettings, DRIVER_LIVE)
    new, why = p.propose({"limits.v_max": 0.12, "gains.k_x": 3})
    assert why == "" and new.limits.v_max == 0.12 and new.gains.k_x == 3.0
    assert p.settings.limits.v_max == 0.3  # nothing is kept until commit
    p.commit({"limits.v_max": 0.12}, new)
    assert p.settings.limits.v_max == 0.12
    # the next proposal starts from the committed values
    assert p.propose({"gains.k_y": 10.0})[0].limits.v_max == 0.12
    for changes, text in [
        ({"limits.v_max": -1.0}, "parameter limits.v_max must be > 0.0, got -1.0"),
        ({"limits.v_max": "fast"}, "parameter limits.v_max must be a number, got 'fast'"),
        ({"limits.v_min": 0.5}, "parameter limits.v_min must be <= 0.0"),
        ({"timeouts.pose_timeout_s": float("nan")}, "must be finite"),
    ]:
        new, why = p.propose(changes)
        assert new is None and why.startswith("node: ") and text in why, why
    # one bad value refuses the whole set: nothing of it applies
    new, why = p.propose({"gains.k_x": 5.0, "limits.v_max": 0.0})
    assert new is None and "limits.v_max" in why


def test_read_only_parameters_are_refused_and_unknown_ones_are_left_alone():
    p = started(DriverSettings, DRIVER_LIVE)
    new, why = p.propose({"control_rate_hz": 5.0, "limits.v_max": 0.2})
    assert new is None and "read-only" in why and "control_rate_hz" in why
    new, why = p.propose({"use_sim_time": True})  # not this class's: the node's own business
    assert why == "" and new is p.settings


def test_a_live_entry_that_names_no_parameter_is_a_programming_error():
    with pytest.raises(TypeError, match=r"limits\.vmax"):
        SettingsParameters(DriverSettings, ("limits.vmax",))


@pytest.mark.parametrize(
    ("cls", "live", "fixed"),
    [
        (
            DriverSettings,
            DRIVER_LIVE,
            {"control_rate_hz", "cmd_vel_stamped", "barrier.enabled", "startup_hold_s"},
        ),
        (MotorsNodeSettings, MOTORS_LIVE, {"motors.backend", "motors.i2c_address", "startup_hold_s"}),
        (
            PlannerNodeSettings,
            PLANNER_LIVE,
            {"scenario_file", "planner", "safety_margin_m", "goal_state_file"},
        ),
    ],
)
def test_what_cannot_change_safely_while_running_is_read_only(cls, live, fixed):
    p = SettingsParameters(cls, live)
    assert all(p.read_only(n) for n in fixed)
    assert not p.read_only(sorted(p.live)[0])


def test_sim_node_live_parameters_exist():
    from formation_planner.ros.sim_node import LIVE_PARAMETERS

    p = SettingsParameters(SimNodeSettings, LIVE_PARAMETERS)
    assert "cmd_timeout_s" in p.live and p.read_only("scenario_file") and p.read_only("rate_hz")
