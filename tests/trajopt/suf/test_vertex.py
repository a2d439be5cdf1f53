"""The vertex rule (DESIGN §3.4): the calibration values on the anymal nominal stance, and
ρ_vertex ≤ ρ* ≤ (R/r) ρ_vertex on random stances of both robots, against the certified ρ*."""

import numpy as np
import pytest

from trajopt.model.equilibrium import static_equilibrium
from trajopt.model.stances import StanceSamplerConfig, sample_stances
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
