"""The ``suf-vertex`` objective (DESIGN §3.4, §4): its constraints against Pinocchio, its plan
certified by the brute-force support LP, and its options."""

import numpy as np
import pytest

from surrogate.errors import InvalidTask
from tests.reference import heading, jacobians, pyramid, support_lp
from training.cli.main import main
from trajopt.model.symbolic import SymbolicRobot
from trajopt.suf.rho_star import true_suf_of_state
from trajopt.suf.vertex import geodesic_polytope, vertex_suf
from trajopt.transcription.chain import plan
from trajopt.transcription.constraints.vertex import vertex_constraints
from trajopt.transcription.objectives.configured import ConfiguredObjective
from trajopt.transcription.problem import build_problem
from trajopt.transcription.tasks import get_task


def test_vertex_constraints_equal_a_numpy_evaluation_with_pinocchio(anymal, anymal_stances):
    vertices = geodesic_polytope(0).vertices
    rng = np.random.default_rng(3)
    for state in anymal_stances[:4]:
        nc, N = len(state.contacts), len(vertices)
        fn = vertex_constraints(SymbolicRobot(anymal), state.contacts, state.normals, state.mu,
                                anymal.spec.ee_frame, vertices)  # fmt: skip
        rho, D = rng.uniform(10, 60), rng.normal(scale=30, size=(N, 3 * nc))
        out = fn(state.q, state.tau, state.lam, rho, D.ravel())
        base, torque, friction = (np.array(o).ravel() for o in out)
        J_s, J_e = jacobians(anymal, state.q, state.contacts, anymal.spec.ee_frame)
        nb = anymal.n_base
        want_base, want_torque, want_friction = [], [], []
        for j, v in enumerate(vertices):
            want_base.append(J_s[:, :nb].T @ D[j] + rho * J_e[:, :nb].T @ v)
            want_torque.append(state.tau - J_s[:, nb:].T @ D[j] - rho * J_e[:, nb:].T @ v)
            for c in range(nc):
                A = pyramid(state.normals[c], state.mu, heading(state.q))[:4]
                want_friction.append(A @ (state.lam[3 * c : 3 * c + 3] + D[j, 3 * c : 3 * c + 3]))
        np.testing.assert_allclose(base, np.concatenate(want_base), atol=1e-8)
        np.testing.assert_allclose(torque, np.concatenate(want_torque), atol=1e-8)
        np.testing.assert_allclose(friction, np.concatenate(want_friction), atol=1e-8)


@pytest.fixture(scope="module")
def vertex_chain(anymal):
    vertex = ConfiguredObjective("suf-vertex", {"directions": 12})
    return plan(anymal, get_task("pick-place"), vertex, mesh=6).steps


@pytest.mark.slow
def test_the_planned_rho_is_certified_at_every_knot(anymal, vertex_chain):
    """At the solution, ``ρ_k v_j`` is rejectable for every vertex (the reference LP says so),
    so ``ρ_k ≤ ρ_vertex ≤ ρ*`` at every knot; and the plan beats its torque warm start on ρ*."""
    assert [r.objective for r in vertex_chain] == ["feasible", "torque", "suf-exact", "suf-vertex"]
    result = vertex_chain[-1]
    poly = geodesic_polytope(0)
    rho = result.blocks["rho"].ravel()
    assert rho.shape == (5,) and (rho > 5).all()
    star_of = {}
    for k in range(5):
        state = result.trajectory.state(anymal, k)
        for v in poly.vertices:
            t = support_lp(anymal, state, v / poly.circumradius)
            assert t >= rho[k] * poly.circumradius * (1 - 1e-5) - 1e-5
        lp = vertex_suf(anymal, state, 12)
        assert lp.ok and lp.rho >= rho[k] * (1 - 1e-5) - 1e-5
        star = true_suf_of_state(anymal, state, 0.05)
        assert star.ok and star.upper >= rho[k] - 1e-6
        star_of[k] = star.lower
    torque = vertex_chain[1]
    torque_star = [true_suf_of_state(anymal, torque.trajectory.state(anymal, k), 0.05).lower
                   for k in range(5)]  # fmt: skip
    # A margin, not the local optimum's digits: measured 61.1 N against 46.0 N (+33 %) on this instance.
    assert np.mean(list(star_of.values())) > 1.1 * np.mean(torque_star)


def test_the_problem_has_one_recourse_per_vertex_and_foot(anymal):
    vertex = ConfiguredObjective("suf-vertex", {"directions": 42})
    problem = build_problem(anymal, get_task("pick-place"), vertex, knots=6)
    assert problem.layout["recourse"][1] == (3 * 4 * 42, 5) and problem.options == {"directions": 42}
    names = {b.name for b in problem.blocks}
    assert "vertex" in names


def test_options_are_checked(anymal):
    task = get_task("pick-place")
    with pytest.raises(InvalidTask, match="torque objective takes no option directions"):
        ConfiguredObjective("torque", {"directions": 12})
    with pytest.raises(InvalidTask, match="directions must be one of"):
        build_problem(anymal, task, ConfiguredObjective("suf-vertex", {"directions": 13}), knots=6)


def test_plan_cli_refuses_directions_for_another_objective(capsys):
    assert main(["plan", "--objective", "torque", "--directions", "12", "--knots", "6"]) == 2
    assert "--directions is an option of suf-vertex" in capsys.readouterr().err
