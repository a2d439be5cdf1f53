"""The levers of DESIGN §4.2: the norm form of the §3.1 cones and the variable scaling."""

import casadi as ca
import numpy as np
import pytest
from accuracy import IPOPT_TOL

from surrogate.errors import InvalidConfig, InvalidTask
from trajopt.model.symbolic import SymbolicRobot
from trajopt.suf.affine import SufBatchSolver
from trajopt.transcription.chain import plan
from trajopt.transcription.constraints.suf import NORM_SMOOTHING, cone_rows, suf_constraints
from trajopt.transcription.initial_guess import warm_start
from trajopt.transcription.judge import judge_result
from trajopt.transcription.objectives.configured import ConfiguredObjective
from trajopt.transcription.problem import build_problem
from trajopt.transcription.scaling import force_scale, scaled_nlp, variable_scales
from trajopt.transcription.solve import SolveOptions, solve
from trajopt.transcription.surrogate_binding import load_surrogate
from trajopt.transcription.tasks import get_task


def test_the_norm_form_is_never_looser_than_the_cone():
    rng = np.random.default_rng(3)
    x_sq, t = ca.SX.sym("x_sq"), ca.SX.sym("t")
    f = ca.Function("rows", [x_sq, t], [cone_rows(x_sq, t, "squared"), cone_rows(x_sq, t, "norm")])
    norms, ts = rng.uniform(0, 2, 2000), rng.uniform(0, 2, 2000)
    sq, nrm = (np.array(v).ravel() for v in f(norms**2, ts))
    inside = nrm <= 0
    assert inside.any() and (~inside).any()
    assert np.all(norms[inside] <= ts[inside])  # norm-feasible implies the exact cone
    margin = ts - norms
    assert np.all(nrm[margin >= NORM_SMOOTHING] <= 0)  # and it loses at most ε
    assert np.all((sq <= 0) == (norms <= ts))
    with pytest.raises(InvalidTask, match="cone form"):
        cone_rows(x_sq, t, "cubic")


def test_norm_rows_hold_inside_the_solvers_optimum(anymal, anymal_stances):
    state = anymal_stances[0]
    res = SufBatchSolver(anymal).solve(state)
    f = suf_constraints(SymbolicRobot(anymal), state.contacts, state.normals, state.mu, anymal.spec.ee_frame,
                        "norm")  # fmt: skip
    K = res.K_lambda_bar.ravel(order="F")
    nb = 3 * anymal.n_base
    at = np.array(f(state.q, state.tau, state.lam, res.rho, K)).ravel()[nb:]
    assert at.max() <= NORM_SMOOTHING + 1e-9  # at ρ exactly, the ε tightening shows
    inner = np.array(f(state.q, state.tau, state.lam, 0.98 * res.rho, 0.98 * K)).ravel()[nb:]
    assert inner.max() < 0
    assert np.array(f(state.q, state.tau, state.lam, 1.05 * res.rho, 1.05 * K)).ravel()[nb:].max() > 0


def test_suf_exact_with_norm_cones_is_certified(anymal):
    norm = {"cone_form": "norm"}
    chain = plan(anymal, get_task("pick-place"), ConfiguredObjective("suf-exact", norm), mesh=8).steps
    exact = chain[-1]
    check = judge_result(exact, rho_star=False)
    rho = exact.blocks["rho"].ravel()
    assert np.all(rho <= check.affine + 1e-6)  # a lower bound of the exact affine SUF ...
    np.testing.assert_allclose(rho, check.affine, rtol=2e-3)  # ... that loses little
    with pytest.raises(InvalidTask, match="cone form"):
        cubic = ConfiguredObjective("suf-exact", {"cone_form": "cubic"})
        build_problem(anymal, get_task("pick-place"), cubic, knots=6)


def test_variable_scales_follow_the_robot(anymal):
    problem = build_problem(anymal, get_task("pick-place"), "suf-exact", knots=6)
    s = variable_scales(problem)
    weight = force_scale(anymal)
    assert weight == pytest.approx(anymal.total_mass * 9.81 / 4)
    np.testing.assert_allclose(problem.unpack(s, "lam"), weight)
    np.testing.assert_allclose(problem.unpack(s, "K"), weight)
    np.testing.assert_allclose(problem.unpack(s, "tau")[:, 2], anymal.tau_max)
    np.testing.assert_allclose(problem.unpack(s, "q"), 1.0)


def test_scaling_changes_the_iterates_not_the_optimum(panda):
    """Started at the unscaled optimum, the scaled solve stays there: the substitution is exact."""
    problem = build_problem(panda, get_task("arm-line"), "torque", knots=6)
    plain = solve(problem)
    scaled = solve(problem, SolveOptions(scale_variables=True), x0=plain.x)
    assert plain.success and scaled.success
    assert scaled.cost == pytest.approx(plain.cost, rel=IPOPT_TOL)  # two IPOPT stops at one optimum
    np.testing.assert_allclose(scaled.blocks["tau"], plain.blocks["tau"], atol=1e-4)
    assert scaled.max_violation < 1e-8


def test_scaled_user_derivatives_follow_the_chain_rule():
    x, p = ca.MX.sym("x", 2), ca.MX.sym("p", 0)
    lf, lg = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", 1)
    f, g = x[0] ** 2 * x[1] + ca.sin(x[1]), x[0] * x[1] ** 3
    L = lf * f + lg * g
    extra = {
        "grad_f": ca.Function("grad_f", [x, p], [f, ca.gradient(f, x)], ["x", "p"], ["f", "grad"]),
        "jac_g": ca.Function("jac_g", [x, p], [g, ca.jacobian(g, x)], ["x", "p"], ["g", "jac_g_x"]),
        "hess_lag": ca.Function(
            "hess_lag", [x, p, lf, lg], [ca.triu(ca.hessian(L, x)[0])], ["x", "p", "lam_f", "lam_g"], ["hess"]
        ),  # fmt: skip
    }
    s = np.array([3.0, 0.5])
    nlp, out = scaled_nlp({"x": x, "f": f, "g": g}, extra, s)
    y = nlp["x"]
    fy, gy = ca.Function("fg", [y], [nlp["f"], nlp["g"]]).call([y])
    reference = {  # CasADi's own derivatives of the scaled NLP
        "grad": ca.Function("r", [y], [ca.gradient(fy, y)]),
        "jac": ca.Function("r", [y], [ca.jacobian(gy, y)]),
        "hess": ca.Function("r", [y, lf, lg], [ca.triu(ca.hessian(lf * fy + lg * gy, y)[0])]),
    }
    at = np.array([0.7, -1.3])
    grad, jac = out["grad_f"](at, [])[1], out["jac_g"](at, [])[1]
    np.testing.assert_allclose(np.array(grad), np.array(reference["grad"](at)), rtol=1e-12)
    np.testing.assert_allclose(np.array(jac), np.array(reference["jac"](at)), rtol=1e-12)
    np.testing.assert_allclose(np.array(out["hess_lag"](at, [], 0.8, -1.7)),
                               np.array(reference["hess"](at, 0.8, -1.7)), rtol=1e-12)  # fmt: skip


@pytest.mark.slow
def test_a_scaled_reduced_plan_stays_at_the_unscaled_optimum(panda):
    surrogate = load_surrogate(panda, "checkpoints/panda")
    task = get_task("arm-line")
    plain = plan(panda, task, ConfiguredObjective("suf-surrogate", surrogate=surrogate), mesh=6).final
    scaled = solve(plain.problem, SolveOptions(scale_variables=True), x0=plain.x)
    assert scaled.success
    assert scaled.cost == pytest.approx(plain.cost, rel=IPOPT_TOL)  # two IPOPT stops at one optimum
    np.testing.assert_allclose(scaled.x, plain.x, atol=1e-4)


def test_the_lever_benchmark_shares_the_start_and_reports_ratios(panda):
    from bench.levers import NORM, SQUARED, Lever, bench_levers, tables

    levers = (Lever("squared", objective_options=SQUARED), Lever("norm", objective_options=NORM))
    result = bench_levers(panda, knots=(6, 4), tasks=("arm-line",), levers=levers)
    rows = result["rows"]
    assert [(r.knots, r.lever) for r in rows] == [(4, "squared"), (4, "norm"), (6, "squared"), (6, "norm")]
    assert all(r.status == "Solve_Succeeded" and r.chain_time > r.wall_time for r in rows)
    first, last = rows[0], rows[2]
    squared = result["summary"][0]
    assert squared["iterations"] == f"{first.iterations} / {last.iterations}"
    assert squared["iterations 6/4"] == f"{last.iterations / first.iterations:.2f}×"
    # On a fixed base the SUF has a closed form the two cone forms share, up to ε.
    assert abs(rows[2].suf_mean - rows[3].suf_mean) < 1e-2 * rows[2].suf_mean
    assert "## Growth per lever" in tables(result)


@pytest.mark.parametrize("flags, objective", [(["--cone-form", "norm"], "torque"),
                                              (["--motion-weight", "0.1"], "suf-vertex")])  # fmt: skip
def test_plan_cli_refuses_an_option_of_another_objective(tmp_path, capsys, panda, flags, objective):
    from training.cli.main import main

    code = main(["plan", "--task", "pick-place", "--objective", objective, *flags, "--out", str(tmp_path)])
    err = capsys.readouterr().err
    assert code == 2 and f"not of {objective}" in err
    with pytest.raises(InvalidTask, match="motion weight"):
        build_problem(panda, get_task("arm-line"), ConfiguredObjective("suf-exact", {"motion_weight": -1.0}),
                      knots=4)  # fmt: skip


def test_the_mumps_ordering_changes_the_rounding_not_the_steps(anymal):
    """The ordering permutes the KKT factorisation, not its solution: the same first iterates.

    Not the same converged plan: the problem is non-convex, and rounding alone can lead IPOPT
    to another local optimum over tens of iterations.
    """
    task = get_task("pick-place")
    torque = plan(anymal, task, "torque", mesh=8).final
    problem = build_problem(anymal, task, "suf-exact", knots=8)
    x0 = warm_start(problem, torque)
    amd = solve(problem, SolveOptions(max_iter=3), x0)
    auto = solve(problem, SolveOptions(max_iter=3, mumps_pivot_order=7, mumps_permuting_scaling=7), x0)
    assert amd.iterations == auto.iterations == 3
    np.testing.assert_allclose(auto.x, amd.x, rtol=0, atol=1e-7 * (1 + np.abs(amd.x).max()))
    with pytest.raises(InvalidConfig, match="mumps_pivot_order"):
        SolveOptions(mumps_pivot_order=9)
    with pytest.raises(InvalidConfig, match="mumps_permuting_scaling"):
        SolveOptions(mumps_permuting_scaling=-1)
