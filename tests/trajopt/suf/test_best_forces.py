"""The best-force SUF (DESIGN §3.5): against a cvxpy formulation, never below the min-norm SUF, and
achieved by the state it returns."""

import numpy as np
import pytest

from tests.accuracy import SUF_RTOL
from tests.reference import cvxpy_best_force_suf
from trajopt.model.conic import default_settings
from trajopt.model.equilibrium import static_equilibrium, static_residual
from trajopt.suf.affine import SufBatchSolver
from trajopt.suf.best_forces import best_force_suf


def test_best_forces_match_cvxpy_and_beat_minimum_norm_forces(anymal, anymal_stances):
    solver = SufBatchSolver(anymal)
    checked = compared = 0
    for state in anymal_stances[:8]:
        still = static_equilibrium(anymal, state.q, state.contacts, state.mu, state.normals)
        best = best_force_suf(anymal, state.q, state.contacts, state.mu, state.normals)
        assert best.ok
        try:
            reference = cvxpy_best_force_suf(anymal, state.q, state.contacts, state.mu, state.normals)
        except AssertionError:  # cvxpy's Clarabel stops at optimal_inaccurate on some stances
            reference = None
        if reference is not None:
            assert best.rho == pytest.approx(reference, rel=CLARABEL_REL_ACCURACY)
            compared += 1
        minimum_norm = solver.solve(still)
        assert best.rho >= minimum_norm.rho - 1e-6
        assert static_residual(anymal, best.state) < 1e-6  # the forces hold the configuration still
        assert solver.solve(best.state).rho == pytest.approx(best.rho, rel=CLARABEL_REL_ACCURACY + SUF_RTOL)
        checked += 1
    assert checked == 8 and compared >= 4


def test_on_a_fixed_base_there_is_no_force_to_choose(panda):
    q = panda.q_nominal + np.random.default_rng(0).uniform(-0.3, 0.3, panda.model.nq)
    best = best_force_suf(panda, q)
    fixed = SufBatchSolver(panda).solve(static_equilibrium(panda, q)).rho
    assert best.ok and best.rho == pytest.approx(fixed, abs=1e-6)


def test_suf_command_prints_the_best_forces(tmp_path, capsys):
    import json

    from training.cli.main import main

    assert main(["suf", "--best-forces", "--json", str(tmp_path / "s.json")]) == 0
    out = capsys.readouterr().out
    assert "Best-force SUF (docs/DESIGN.md §3.5): 54.537 N (solved)" in out and "best λ [N]" in out
    payload = json.loads((tmp_path / "s.json").read_text())
    assert payload["best_forces"]["rho"] == pytest.approx(54.537, abs=1e-3) and payload["rho"] < 44


def test_the_true_suf_does_not_depend_on_the_forces_that_hold_the_configuration(anymal, anymal_stances):
    from trajopt.suf.rho_star import true_suf_of_state

    for state in anymal_stances[:3]:
        best = best_force_suf(anymal, state.q, state.contacts, state.mu, state.normals)
        still = static_equilibrium(anymal, state.q, state.contacts, state.mu, state.normals)
        a, b = true_suf_of_state(anymal, still, 0.02), true_suf_of_state(anymal, best.state, 0.02)
        assert a.ok and b.ok and abs(a.lower - b.lower) <= 0.05
        assert best.rho <= b.upper + 1e-6  # ρ_best ≤ ρ*(q)


CLARABEL_REL_ACCURACY = 2 * default_settings().reduced_tol_gap_rel
"""Two Clarabel solves of one SOCP agree to this (1e-4 relative), not to round-off.

``BestForceSolver`` accepts Clarabel's ``AlmostSolved``, whose relative duality gap is at most
``reduced_tol_gap_rel`` (5e-5); each answer is within its gap of the optimum, so two answers
are within twice that of each other. A kept solver keeps its first equilibration and so takes
another iterate path than a fresh one (3e-7 relative apart on an AMD EPYC, 4e-10 elsewhere).
A stale update would be off by newtons: the stances' values differ by more than 1 N."""


def test_a_kept_solver_gives_the_fresh_solves_values_on_many_stances():
    from trajopt.model.robots import load_robot
    from trajopt.model.stances import StanceSamplerConfig, sample_stances
    from trajopt.suf.best_forces import BestForceSolver, best_force_suf

    robot = load_robot("anymal_kinova")
    stances, _ = sample_stances(robot, 6, np.random.default_rng(12), StanceSamplerConfig(lifted_fraction=0.0))
    kept = BestForceSolver(robot)
    values = []
    for drawn in stances:
        s = drawn.state
        if s.contacts != robot.spec.contact_frames:
            continue
        again = kept.solve(s.q, s.mu, s.normals)
        fresh = best_force_suf(robot, s.q, s.contacts, s.mu, s.normals)
        assert again.ok and again.rho == pytest.approx(fresh.rho, rel=CLARABEL_REL_ACCURACY)
        values.append(again.rho)
    assert len(values) >= 3 and np.ptp(values) > 1.0  # different stances, different values: the update took


def test_an_answer_failing_the_recomputed_constraints_is_never_reported(anymal, anymal_stances, monkeypatch):
    """The affine solver's certification (DESIGN §3.1) holds for ρ_best too: a solver answer whose ρ is
    10 % too large, or whose forces do not balance gravity, comes back uncertified with no value."""
    import dataclasses

    from trajopt.suf import best_forces

    state = anymal_stances[0]
    honest = best_force_suf(anymal, state.q, state.contacts, state.mu, state.normals)
    assert honest.ok and honest.status in ("solved", "almost_solved")
    real_solve = best_forces.PatternSolver.solve
    m = 3 * len(state.contacts)
    for damage in ("rho", "lam"):

        def damaged(self, values, b, damage=damage):
            sol = real_solve(self, values, b)
            x = np.array(sol.x)
            if damage == "rho":
                x[0] *= 1.1
            else:
                x[1 + 3 * m :] *= 1.01
            return dataclasses.replace(sol, x=x)

        monkeypatch.setattr(best_forces.PatternSolver, "solve", damaged)
        bad = best_force_suf(anymal, state.q, state.contacts, state.mu, state.normals)
        assert bad.status == "uncertified" and not bad.ok and np.isnan(bad.rho) and bad.state is None
