"""The NLP assembled from per-knot functions against CasADi's own derivatives of the whole problem."""

import casadi as ca
import numpy as np
import pytest

from trajopt.transcription.knots.store import KnotFunctions
from trajopt.transcription.nlp import nlp_of
from trajopt.transcription.objectives.configured import ConfiguredObjective
from trajopt.transcription.problem import build_problem
from trajopt.transcription.tasks import get_task


def _reference(problem):
    """g, its Jacobian and the Lagrangian's Hessian (upper triangle) by CasADi AD of the expanded graph."""
    x = ca.SX.sym("x", problem.x.shape[0])
    f, g = ca.Function("fg", [problem.x], [problem.f, problem.g]).expand()(x)
    lf, lg = ca.SX.sym("lf"), ca.SX.sym("lg", g.shape[0])
    H = ca.triu(ca.hessian(lf * f + ca.dot(lg, g), x)[0])
    return ca.Function("ref", [x, lf, lg], [f, ca.gradient(f, x), g, ca.jacobian(g, x), H])


CASES = [
    ("anymal_kinova", "pick-place", "suf-exact", {}),
    ("anymal_kinova", "leg-lift", "suf-vertex", {"directions": 12}),
    ("anymal_kinova", "footstep", "suf-exact", {}),
    ("anymal_kinova", "pick-place-ramp", "suf-exact", {}),
    ("panda", "arm-line", "suf-exact", {"cone_form": "squared"}),
    ("anymal_kinova", "pick-place", "torque", {}),
]


@pytest.mark.parametrize("robot_name,task,objective,options", CASES)
def test_assembled_derivatives_equal_casadi_ad(robot_name, task, objective, options, request):
    robot = (
        request.getfixturevalue("anymal")
        if robot_name == "anymal_kinova"
        else request.getfixturevalue("panda")
    )
    functions = KnotFunctions.for_robot(robot, "virtual-machine")
    problem = build_problem(
        robot, get_task(task), ConfiguredObjective(objective, options), knots=5, functions=functions
    )
    assert problem.mapped, "the heavy rows are mapped knot functions"
    nlp, opts = nlp_of(problem)
    rng = np.random.default_rng(3)
    x = rng.normal(size=problem.x.shape[0])
    lf, lg = 0.7, rng.normal(size=problem.g.shape[0])
    f_ref, grad_ref, g_ref, J_ref, H_ref = _reference(problem)(x, lf, lg)
    f, grad = opts["grad_f"](x, [])
    g, J = opts["jac_g"](x, [])
    H = opts["hess_lag"](x, [], lf, lg)
    g_nlp = ca.Function("g", [nlp["x"]], [nlp["g"]])(x)
    scale = 1.0 + float(np.abs(np.array(H_ref)).max())
    assert float(f) == pytest.approx(float(f_ref), rel=1e-12, abs=1e-12)
    np.testing.assert_allclose(np.array(grad).ravel(), np.array(grad_ref).ravel(), rtol=1e-11, atol=1e-11)
    np.testing.assert_allclose(np.array(g), np.array(g_ref), rtol=1e-11, atol=1e-9)
    np.testing.assert_allclose(np.array(g_nlp), np.array(g_ref), rtol=1e-11, atol=1e-9)
    np.testing.assert_allclose(np.array(ca.densify(J)), np.array(ca.densify(J_ref)), rtol=1e-10, atol=1e-9)
    np.testing.assert_allclose(
        np.array(ca.densify(H)), np.array(ca.densify(H_ref)), rtol=1e-9, atol=1e-12 * scale
    )


def test_a_mapped_argument_must_select_variables(anymal):
    from trajopt.transcription.knots.assembly import selection_index

    x = ca.MX.sym("x", 4)
    assert selection_index(x, [x[[2, 0]], x[[1]]]).ravel().tolist() == [2, 0, 1]
    with pytest.raises(ValueError, match="entries of the variables"):
        selection_index(x, [2 * x[[0]]])
    with pytest.raises(ValueError, match="entries of the variables"):
        selection_index(x, [x[[0]] + 1])


def test_the_learned_cost_keeps_its_own_derivatives(anymal):
    """suf-surrogate (reduced): the assembled NLP's gradient and Hessian against the expanded one's."""
    from trajopt.transcription.surrogate_binding import load_surrogate

    surrogate = load_surrogate(anymal, "checkpoints/anymal_kinova")
    configured = ConfiguredObjective("suf-surrogate", surrogate=surrogate, form="reduced")
    problems = {
        e: build_problem(
            anymal, get_task("pick-place"), configured, knots=4, functions=KnotFunctions.for_robot(anymal, e)
        )
        for e in ("expanded", "virtual-machine")
    }
    rng = np.random.default_rng(5)
    x = 0.1 * rng.normal(size=problems["expanded"].x.shape[0])
    x[: anymal.model.nq * 4] = np.tile(problems["expanded"].q_init, 4)
    lg = rng.normal(size=problems["expanded"].g.shape[0])
    out = {}
    for e, problem in problems.items():
        _, opts = nlp_of(problem)
        f, grad = opts["grad_f"](x, [])
        out[e] = (
            float(f),
            np.array(grad).ravel(),
            np.array(ca.densify(ca.triu(opts["hess_lag"](x, [], 0.3, lg)))),
        )
    (f0, g0, H0), (f1, g1, H1) = out["expanded"], out["virtual-machine"]
    assert f1 == pytest.approx(f0, rel=1e-12)
    np.testing.assert_allclose(g1, g0, rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(H1, H0, rtol=1e-9, atol=1e-9 * (1 + np.abs(H0).max()))


def test_the_features_as_a_knot_function_equal_the_mapped_sx_ones(anymal):
    from trajopt.transcription.knots.features import CompiledKnotFeatures
    from trajopt.transcription.reduced_cost import KnotFeatures
    from trajopt.transcription.surrogate_binding import load_surrogate

    surrogate = load_surrogate(anymal, "checkpoints/anymal_kinova")
    K, rng = 3, np.random.default_rng(2)
    masks, normals = np.array([[1, 1, 1, 1], [1, 0, 1, 1], [1, 1, 0, 1.0]]), np.tile([0, 0.1, 1.0], 4)
    plain = KnotFeatures(surrogate, masks, normals, 0.6)
    knot = CompiledKnotFeatures(
        surrogate, masks, normals, 0.6, KnotFunctions.for_robot(anymal, "virtual-machine")
    )
    nq = anymal.model.nq
    V = np.r_[np.tile(anymal.q_nominal, K), rng.normal(size=(anymal.nj + 12) * K)]
    V[: nq * K] += 0.05 * rng.normal(size=nq * K)
    W = rng.normal(size=(plain.values(V).shape[0], K))
    np.testing.assert_allclose(knot.values(V), plain.values(V), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(knot.jacobians(V), plain.jacobians(V), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(knot.curvature(V, W), plain.curvature(V, W), rtol=1e-10, atol=1e-10)
