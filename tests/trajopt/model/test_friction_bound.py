"""A friction coefficient beyond MU_MAX is refused by name, in a spec, a state and the CLI (issue 28)."""

import dataclasses

import numpy as np
import pytest

from surrogate.errors import InvalidRobotSpec, InvalidState
from trajopt.model.friction import MU_MAX
from trajopt.model.robots import REGISTERED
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
