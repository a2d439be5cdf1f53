"""Spec and state numbers beyond what they mean are refused by name (issue 28): the friction coefficient,
torque limits, and a robot name that would name folders outside the output tree."""

import dataclasses

import numpy as np
import pytest

from surrogate.errors import InvalidRobotSpec, InvalidState
from trajopt.model.friction import MU_MAX
from trajopt.model.robots import REGISTERED, TORQUE_LIMIT_MAX, load_robot
from trajopt.model.state import make_state


@pytest.mark.parametrize("mu", [1e308, 10 * MU_MAX, 0.0, -1.0, float("inf")])
def test_a_spec_friction_outside_its_range_is_refused(mu):
    with pytest.raises(InvalidRobotSpec, match="friction"):
        dataclasses.replace(REGISTERED["panda"], friction=mu)


def test_a_state_friction_outside_its_range_is_refused_and_the_bound_itself_is_accepted(anymal):
    zeros = np.zeros(anymal.nj)
    with pytest.raises(InvalidState, match="mu"):
        make_state(anymal, anymal.q_nominal, zeros, np.zeros(12), mu=1e308)
    assert make_state(anymal, anymal.q_nominal, zeros, np.zeros(12), mu=MU_MAX).mu == MU_MAX


@pytest.mark.parametrize("limit", [1e10, 1e300, 0.0])
def test_a_torque_limit_outside_its_range_is_refused(limit):
    with pytest.raises(InvalidRobotSpec, match="torque_limits"):
        dataclasses.replace(REGISTERED["panda"], torque_limits={"panda_joint4": limit})
    spec = dataclasses.replace(REGISTERED["panda"], name="panda_strong", torque_limits={"panda_joint4": 1e3})
    assert load_robot(spec).tau_max.max() == 1e3 <= TORQUE_LIMIT_MAX


@pytest.mark.parametrize("name", ["../../../tmp/evil", "", ".", "..", ".hidden", "a/b", "x" * 65, "a b"])
def test_a_robot_name_that_is_not_a_plain_folder_name_is_refused(name):
    with pytest.raises(InvalidRobotSpec, match="robot name"):
        dataclasses.replace(REGISTERED["panda"], name=name)
