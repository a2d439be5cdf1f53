"""The vertex rule (DESIGN §3.4): the calibration values on the anymal nominal stance, and
ρ_vertex ≤ ρ* ≤ (R/r) ρ_vertex on random stances of both robots, against the certified ρ* and
the brute-force support LP of tests/reference.py; the order with the affine SUF."""

import numpy as np
import pytest

from surrogate.errors import InvalidConfig
from tests.reference import sampled_rho_star, support_lp
from trajopt.model.equilibrium import static_equilibrium
from trajopt.model.stances import StanceSamplerConfig, sample_stances
from trajopt.suf.affine import SufBatchSolver
from trajopt.suf.rho_star import true_suf_of_state
from trajopt.suf.vertex import geodesic_polytope, vertex_suf


@pytest.mark.parametrize("level, count, ratio", [(0, 12, 1.258), (1, 42, 1.070), (2, 162, 1.018)])
def test_polytopes_contain_the_unit_ball_with_the_stated_ratio(level, count, ratio):
    poly = geodesic_polytope(level)
    assert len(poly.vertices) == count and poly.circumradius == pytest.approx(ratio, abs=1e-3)
    norms = np.linalg.norm(poly.vertices, axis=1)
    np.testing.assert_allclose(norms, poly.circumradius, rtol=1e-9)  # all on one sphere
    u = np.random.default_rng(0).normal(size=(2000, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    # every unit vector is inside the hull: its support in the vertex directions is >= 1
    assert (np.max(u @ poly.vertices.T, axis=1) >= 1 - 1e-9).all()


@pytest.mark.parametrize("directions, expected", [(12, 54.68), (42, 55.96)])
def test_calibration_on_the_anymal_nominal_stance(anymal, directions, expected):
    """Values computed independently (in the issue) for minimum-norm forces, μ = 0.7."""
    state = static_equilibrium(anymal, anymal.q_nominal)
    result = vertex_suf(anymal, state, directions)
    assert result.ok and result.rho == pytest.approx(expected, abs=0.01)
    prefix = f"d{result.binding_direction} "
    assert result.binding_rows and all(r.startswith(prefix) for r in result.binding_rows)


@pytest.mark.parametrize("name", ["anymal_kinova", "panda"])
def test_the_vertex_bound_brackets_the_certified_true_suf(name, request):
    robot = request.getfixturevalue("anymal" if name == "anymal_kinova" else "panda")
    drawn, _ = sample_stances(robot, 6, np.random.default_rng(8), StanceSamplerConfig(lifted_fraction=0.3))
    checked = 0
    for state in (d.state for d in drawn):
        v = vertex_suf(robot, state, 12)
        star = true_suf_of_state(robot, state, 0.05)
        if not (v.ok and star.ok):
            continue
        assert v.rho <= star.upper + 1e-6
        assert star.lower <= v.ratio * v.rho + 1e-6
        checked += 1
    assert checked >= 4


@pytest.mark.parametrize("directions", [12, 42])
def test_every_vertex_force_is_rejectable_by_the_reference_lp(anymal, anymal_stances, directions):
    """The independent support LP (tests/reference.py) reaches ρ_vertex·R along every vertex,
    and its brute-force estimate of ρ* over 200 directions is never below ρ_vertex."""
    poly = geodesic_polytope({12: 0, 42: 1}[directions])
    checked = 0
    for state in anymal_stances[:5]:
        v = vertex_suf(anymal, state, directions)
        if not v.ok:
            continue
        reach = [support_lp(anymal, state, u / poly.circumradius) for u in poly.vertices]
        assert min(reach) >= v.rho * poly.circumradius * (1 - 1e-6) - 1e-6
        assert sampled_rho_star(anymal, state) >= v.rho - 1e-6
        assert v.recourse.shape == (directions, 3 * len(state.contacts))
        checked += 1
    assert checked >= 3


def test_order_with_the_affine_suf(anymal, anymal_stances, panda, panda_stances):
    """Implied: the affine ball B(ρ_aff) ⊂ F contains (ρ_aff/R)·P, so ρ_vertex ≥ ρ_aff/R. On a fixed
    base ρ_aff = ρ*, so also ρ_vertex ≤ ρ_aff. ρ_vertex ≥ ρ_aff itself is not implied on a
    floating base (bench/vertex-*.md counts how often it holds)."""
    for robot, states in ((anymal, anymal_stances[:8]), (panda, panda_stances[:8])):
        solver = SufBatchSolver(robot)
        for state in states:
            v, affine = vertex_suf(robot, state, 12), solver.solve(state)
            if not (v.ok and affine.ok):
                continue
            assert v.rho >= affine.rho / v.ratio - 1e-6
            if not robot.spec.floating_base:
                assert v.rho <= affine.rho + 1e-6


def test_bad_directions_are_refused(anymal):
    with pytest.raises(InvalidConfig, match="directions must be one of"):
        vertex_suf(anymal, static_equilibrium(anymal, anymal.q_nominal), 20)
