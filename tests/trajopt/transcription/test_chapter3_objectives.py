"""The thesis' chapter-3 objectives g_B, g_C, g_D (DESIGN §4.1): each cost against an independent
computation at random states, and each solves the benchmark instance."""

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest
from accuracy import SUF_RTOL

from surrogate.errors import InvalidTask
from tests.reference import jacobians
from trajopt.metrics.manipulability import cholesky_root_det3, scaled_manipulability
from trajopt.suf.affine import fixed_base_closed_form
from trajopt.transcription.chain import plan
from trajopt.transcription.judge import judge_result
from trajopt.transcription.problem import build_problem
from trajopt.transcription.tasks import get_task


def _manipulability_by_hand(robot, q):
    _, J = jacobians(robot, q, (), robot.spec.ee_frame)
    Jw = J @ np.diag(1.0 / robot.tau_max)
    return np.sqrt(np.linalg.det(Jw @ Jw.T))


def test_cholesky_root_det_equals_the_determinant():
    rng = np.random.default_rng(0)
    A = ca.SX.sym("A", 3, 3)
    f = ca.Function("f", [A], [cholesky_root_det3(A)])
    for _ in range(5):
        M = rng.normal(size=(3, 5))
        S = M @ M.T
        assert float(f(S)) == pytest.approx(np.sqrt(np.linalg.det(S)), rel=1e-10)


def _cost_at(problem, q_columns=None, tau_columns=None):
    x = problem.x0.copy()
    if q_columns is not None:
        problem.pack(x, "q", q_columns)
    if tau_columns is not None:
        problem.pack(x, "tau", tau_columns)
    return float(ca.Function("f", [problem.x], [problem.f])(x))


def test_manipulability_cost_equals_the_determinant_formula(panda):
    problem = build_problem(panda, get_task("arm-line"), "manipulability", knots=6)
    Q = np.column_stack([pin.randomConfiguration(panda.model) for _ in range(6)])
    want = -np.mean([_manipulability_by_hand(panda, Q[:, k]) for k in range(5)])
    want /= _manipulability_by_hand(panda, panda.q_nominal)
    assert _cost_at(problem, q_columns=Q) == pytest.approx(want, rel=1e-6)
    assert scaled_manipulability(panda, Q[:, 0]) == pytest.approx(_manipulability_by_hand(panda, Q[:, 0]))


def test_residual_torque_cost_is_the_thesis_sum(panda):
    problem = build_problem(panda, get_task("arm-line"), "residual-torque", knots=6)
    T = np.random.default_rng(1).uniform(-1, 1, (7, 5)) * panda.tau_max[:, None]
    want = -np.sum((panda.tau_max[:, None] - T) ** 2) / (5 * np.sum(panda.tau_max**2))
    assert _cost_at(problem, tau_columns=T) == pytest.approx(want, rel=1e-9)


@pytest.fixture(scope="module")
def chains(panda):
    task = get_task("arm-line")
    return {o: plan(panda, task, o, mesh=11).steps for o in ("torque", "residual-torque", "manipulability",
                                                         "force-polytope", "suf-exact")}  # fmt: skip


@pytest.mark.slow
def test_every_objective_solves_the_benchmark_instance(chains):
    for name, chain in chains.items():
        assert chain[-1].success and chain[-1].objective == name


@pytest.mark.slow
def test_force_polytope_rho_is_the_closed_form_with_zero_torque(panda, chains):
    result = chains["force-polytope"][-1]
    rho = result.blocks["rho"].ravel()
    closed = [fixed_base_closed_form(panda, result.blocks["q"][:, k], np.zeros(panda.nj)) for k in range(10)]
    np.testing.assert_allclose(rho, closed, rtol=1e-5)
    # g_E optimises the residual polytope, which lies inside P(q): its SUF never exceeds g_D's radius
    exact = judge_result(chains["suf-exact"][-1], rho_star=False).affine
    static = [
        fixed_base_closed_form(panda, chains["suf-exact"][-1].blocks["q"][:, k], np.zeros(7))
        for k in range(10)
    ]
    assert (exact[:10] <= np.array(static) * (1 + SUF_RTOL)).all()  # equal where τ = 0 binds nothing


@pytest.mark.slow
def test_residual_torque_pushes_torques_towards_the_lower_limit(panda, chains):
    tau_b = chains["residual-torque"][-1].blocks["tau"]
    tau_a = chains["torque"][-1].blocks["tau"]

    def residual_cost(T):  # the thesis' g_B, as the residual-torque solve minimises it
        return -np.sum((panda.tau_max[:, None] - T) ** 2) / (T.shape[1] * np.sum(panda.tau_max**2))

    # Margins, not a local optimum's digits: measured g_B -1.48 against -0.94 at the torque plan (its warm
    # start), and mean τ -0.35 against 2.13 N·m (1 % of mean τ_max is 0.55 N·m).
    assert residual_cost(tau_b) < residual_cost(tau_a) - 0.1 * abs(residual_cost(tau_a))
    assert np.mean(tau_b) < np.mean(tau_a) - 0.01 * np.mean(panda.tau_max)


def test_force_polytope_refuses_a_floating_base(anymal):
    with pytest.raises(InvalidTask, match="fixed-base robots"):
        build_problem(anymal, get_task("pick-place"), "force-polytope", knots=6)


def test_force_polytope_constraints_hold_exactly_up_to_the_closed_form_at_random_states(panda):
    problem = build_problem(panda, get_task("arm-line"), "force-polytope", knots=6)
    block = next(b for b in problem.blocks if b.name == "force polytope")
    g = ca.Function("g", [problem.x], [problem.g[block.start : block.stop]])
    Q = np.column_stack([pin.randomConfiguration(panda.model) for _ in range(6)])
    rho = np.array([fixed_base_closed_form(panda, Q[:, k], np.zeros(panda.nj)) for k in range(5)])
    for scale, feasible in ((1.0, True), (1.01, False)):
        x = problem.x0.copy()
        problem.pack(x, "q", Q)
        problem.pack(x, "rho", scale * rho[None, :])
        worst = np.array(g(x)).reshape(5, -1).max(axis=1)  # per knot: the binding joint's row
        assert ((worst <= 1e-9) if feasible else (worst > 0)).all()
