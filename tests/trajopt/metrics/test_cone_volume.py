"""g_F's exact label, vol(P′ ∩ C) (DESIGN §4.1): a closed form, Monte Carlo on random panda states, errors."""

import numpy as np
import pytest

from surrogate.errors import InvalidConfig
from tests.reference import jacobians
from trajopt.metrics.cone_volume import ForceCone, cone_volume, polytope_cone_volume
from trajopt.model.equilibrium import static_equilibrium


def test_a_square_pyramid_in_a_cube_has_volume_two_thirds():
    cone = ForceCone((0, 0, 1), 45.0, faces=4)  # cross-section at height z: a square of area 2 z²
    A, b = np.vstack([np.eye(3), -np.eye(3)]), np.ones(6)
    res = polytope_cone_volume(A, b, cone)
    assert res.ok and res.volume == pytest.approx(2 / 3, rel=1e-12)
    assert (cone.halfspaces() @ np.array([0, 0, 1.0]) > 0).all()  # inward normals
    flat = polytope_cone_volume(A, np.r_[1, 1, 0.0, 1, 1, 1], cone)  # z ≤ 0: only the apex is left
    assert flat.ok and flat.volume == 0.0
    open_box = polytope_cone_volume(A[:2], b[:2], cone)  # no cap along the axis
    assert open_box.status == "unbounded"


def _vertices(robot, state, J):
    """Vertices of P′ by brute force: every triple of tight rows, kept if feasible."""
    from itertools import combinations

    A = np.vstack([-J.T, J.T])
    b = np.concatenate([robot.tau_max - state.tau, robot.tau_max + state.tau])
    out = []
    for rows in combinations(range(len(A)), 3):
        M = A[list(rows)]
        if abs(np.linalg.det(M)) < 1e-12:
            continue
        f = np.linalg.solve(M, b[list(rows)])
        if np.all(A @ f <= b + 1e-7):
            out.append(f)
    return np.array(out)


def test_volume_matches_monte_carlo_on_random_states(panda, panda_stances):
    rng = np.random.default_rng(0)
    cone = ForceCone((0.3, -1.0, 0.2), 35.0)
    n, checked = cone.halfspaces(), 0
    for state in panda_stances[:4]:
        res = cone_volume(panda, state, cone)
        if not res.ok:
            continue
        _, J = jacobians(panda, state.q, (), panda.spec.ee_frame)  # independent Jacobian
        reach = 1.2 * np.abs(_vertices(panda, state, J)).max()  # a box around P′
        pts = rng.uniform(-reach, reach, size=(400_000, 3))
        in_polytope = np.all(np.abs(state.tau[None, :] - pts @ J) <= panda.tau_max, axis=1)
        inside = in_polytope & np.all(pts @ n.T >= 0, axis=1)
        estimate = inside.mean() * (2 * reach) ** 3
        sigma = (2 * reach) ** 3 * np.sqrt(inside.mean() * (1 - inside.mean()) / len(pts))
        assert abs(res.volume - estimate) <= 4 * sigma + 1e-9, (res.volume, estimate, sigma)
        checked += 1
    assert checked >= 3


def test_inputs_are_checked(anymal):
    with pytest.raises(InvalidConfig, match="half-angle"):
        ForceCone(half_angle_deg=95)
    with pytest.raises(InvalidConfig, match="fixed-base"):
        cone_volume(anymal, static_equilibrium(anymal, anymal.q_nominal), ForceCone())
