import numpy as np
import pytest
from reference import support_lp

from trajopt.model.equilibrium import static_equilibrium
from trajopt.model.stances import StanceSamplerConfig, sample_stances
from trajopt.model.state import make_state
from trajopt.suf.affine import SufBatchSolver, fixed_base_closed_form
from trajopt.suf.rho_star import true_suf, true_suf_of_state


def _directions(n, seed):
    d = np.random.default_rng(seed).normal(size=(n, 3))
    return d / np.linalg.norm(d, axis=1)[:, None]


def test_nominal_anymal_true_suf_is_58_2(anymal):
    state = static_equilibrium(anymal, anymal.q_nominal, mu=0.7)
    res = true_suf_of_state(anymal, state)
    affine = SufBatchSolver(anymal).solve(state).rho
    assert res.ok and res.upper - res.lower <= 0.05
    assert affine <= res.lower + 1e-7 and res.lower == pytest.approx(58.2, abs=0.05)
    assert res.points.shape == (res.lps, 3) and np.linalg.norm(res.worst_direction) == pytest.approx(1.0)


@pytest.mark.slow
def test_bounds_are_certified_against_a_brute_force_lp(anymal):
    cfg = StanceSamplerConfig(lifted_fraction=0.5)
    stances, _ = sample_stances(anymal, 3, np.random.default_rng(5), cfg)
    solver = SufBatchSolver(anymal)
    for drawn in stances:
        state = drawn.state
        res = true_suf_of_state(anymal, state, tol=0.05)
        assert res.ok and res.upper - res.lower <= 0.05
        assert solver.solve(state).rho <= res.lower + 1e-6
        brute = min(support_lp(anymal, state, u) for u in _directions(2000, 1))
        assert res.lower <= brute + 1e-6 and res.upper <= brute + 0.05


def test_fixed_base_true_suf_equals_affine_and_closed_form(panda):
    rng = np.random.default_rng(2)
    solver = SufBatchSolver(panda)
    for _ in range(5):
        q = panda.q_nominal + rng.uniform(-0.3, 0.3, panda.model.nq)
        state = static_equilibrium(panda, q)
        res = true_suf(panda, state.q, state.tau)
        closed = fixed_base_closed_form(panda, state.q, state.tau)
        assert res.ok and res.lower == pytest.approx(closed, rel=1e-6, abs=1e-6)
        assert solver.solve(state).rho == pytest.approx(res.upper, rel=1e-6, abs=0.05)


def test_invalid_state_has_a_clear_status(panda):
    tau = panda.tau_max * 1.5
    res = true_suf_of_state(panda, make_state(panda, panda.q_nominal, tau))
    assert res.status == "invalid_state" and not res.ok and np.isnan(res.lower) and res.violations


def test_a_stalled_warm_start_is_solved_from_scratch(anymal):
    import json
    from pathlib import Path

    from datagen.labels import state_from_row

    row = json.loads((Path(__file__).parents[2] / "data" / "hard_true_suf_state.json").read_text())
    state = state_from_row(anymal, row)
    res = true_suf_of_state(anymal, state)
    assert res.ok and res.cold_restarts >= 1
    brute = min(support_lp(anymal, state, u) for u in _directions(2000, 3))
    assert res.lower <= brute + 1e-6 and res.upper <= brute + 0.05
