"""Property tests (Hypothesis, derandomised): where the robot stands and which way it faces do
not change its SUF, and extreme but valid inputs get a certified answer or a named refusal."""

from functools import cache

import numpy as np
import pinocchio as pin
from accuracy import TWO_SUF_RTOL
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from surrogate.errors import EquilibriumInfeasible
from trajopt.model.equilibrium import static_equilibrium
from trajopt.model.robots import load_robot
from trajopt.model.stances import StanceSamplerConfig, sample_stances
from trajopt.model.state import make_state
from trajopt.suf.affine import SufBatchSolver
from trajopt.suf.certify import CERTIFY_TOL
from trajopt.suf.rho_star import true_suf_of_state

PROPERTY = settings(max_examples=25, deadline=None, derandomize=True,
                    suppress_health_check=[HealthCheck.too_slow])  # fmt: skip
NAMED = {"solved", "almost_solved", "invalid_state", "uncertified", "infeasible", "numerical_error",
         "insufficient_progress", "max_iterations"}  # fmt: skip


@cache
def _pool():
    robot = load_robot("anymal_kinova")
    stances, _ = sample_stances(
        robot, 12, np.random.default_rng(21), StanceSamplerConfig(lifted_fraction=0.3)
    )
    return robot, [s.state for s in stances]


def _moved(robot, state, shift, yaw):
    """The same stance translated by ``shift`` and turned by ``yaw`` about the world z-axis."""
    R = pin.utils.rotate("z", yaw)
    q = state.q.copy()
    base = pin.XYZQUATToSE3(q[:7])
    q[:7] = pin.SE3ToXYZQUAT(pin.SE3(R @ base.rotation, R @ base.translation + shift))
    lam = (state.lam.reshape(-1, 3) @ R.T).ravel()
    normals = state.normals @ R.T
    return make_state(robot, q, state.tau, lam, state.contacts, state.mu, normals)


magnitudes = st.floats(min_value=-1e15, max_value=1e15, allow_nan=False, allow_infinity=False)


@PROPERTY
@given(
    index=st.integers(0, 11), x=magnitudes, y=magnitudes, z=st.floats(-1e3, 1e3), yaw=st.floats(-np.pi, np.pi)
)
def test_translated_and_yawed_states_have_the_same_suf(index, x, y, z, yaw):
    robot, states = _pool()
    state = states[index]
    solver = SufBatchSolver(robot)
    a, b = solver.solve(state), solver.solve(_moved(robot, state, np.array([x, y, z]), yaw))
    assert a.status == b.status
    assert np.isclose(a.rho, b.rho, rtol=TWO_SUF_RTOL, atol=1e-9, equal_nan=True)  # two solves
    ta, tb = (
        true_suf_of_state(robot, state),
        true_suf_of_state(robot, _moved(robot, state, np.array([x, y, z]), yaw)),
    )
    assert ta.status == tb.status and abs(ta.lower - tb.lower) <= 0.05 + 1e-6


@PROPERTY
@given(mu=st.floats(1e-4, 1e4), height=st.floats(-1e12, 1e12), slope=st.floats(0.0, 1.4))
def test_extreme_but_valid_states_are_certified_or_refused_by_name(mu, height, slope):
    robot, _ = _pool()
    q = robot.q_nominal.copy()
    q[2] = height
    normal = np.array([np.sin(slope), 0.0, np.cos(slope)])
    try:
        state = static_equilibrium(robot, q, mu=mu, normals=np.tile(normal, (4, 1)))
    except EquilibriumInfeasible:
        return  # a named refusal: no forces in these pyramids hold the robot
    result = SufBatchSolver(robot).solve(state)
    assert result.status in NAMED
    if result.ok:
        assert np.isfinite(result.rho) and result.rho >= 0
        assert result.status in CERTIFY_TOL  # certified against the recomputed constraints
    else:
        assert np.isnan(result.rho)
