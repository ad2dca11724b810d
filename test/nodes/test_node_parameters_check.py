"""ros2 param set validation (node_parameters.Spec.check) on its own, without rclpy's type check.

Regression (fuzz, issue 9): a string, a bool or a list passed the range check of a numeric
parameter (and a number that of a string one); only rclpy's declared-type check stopped them.
"""

import math

import pytest
from rclpy.parameter import Parameter

from hydrodrive_ros.nodes.can_bridge import SPECS as BRIDGE_SPECS
from hydrodrive_ros.nodes.node_parameters import check_changes
from hydrodrive_ros.nodes.plant_sim import SPECS as PLANT_SPECS

SPECS = {s.name: s for s in (*BRIDGE_SPECS, *PLANT_SPECS)}


@pytest.mark.parametrize("name,value", [
    ("command_timeout", "0.3"), ("command_timeout", True), ("command_timeout", [0.3]), ("command_timeout", math.nan),
    ("command_timeout", math.inf), ("command_timeout", 100.0), ("max_counter_jump", 2.0), ("max_counter_jump", 16),
    ("engine_speed_mode", 1), ("engine_speed_mode", "broken"), ("noise", 1), ("channel", 0),
    ("engine_profile", ["0", "745"]), ("engine_profile", "0 745"),
])
def test_wrong_type_or_value_is_refused_with_the_name(name, value):
    result = check_changes(SPECS, [Parameter(name, value=value)])
    assert not result.successful and result.reason.startswith(f"{name}: ")


@pytest.mark.parametrize("name,value", [
    ("command_timeout", 0.5), ("command_timeout", 1), ("max_counter_jump", 5), ("engine_speed_mode", "silent"),
    ("noise", False), ("engine_profile", [0.0, 745.0, 10.0, 1500.0]), ("channel", "vcan1"),
])
def test_allowed_values_pass(name, value):
    assert check_changes(SPECS, [Parameter(name, value=value)]).successful
