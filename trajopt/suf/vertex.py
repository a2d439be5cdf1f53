"""The vertex rule: a second certified lower bound of the true SUF ρ*, one LP per state.

Let ``P ⊇ B(0, 1)`` be a polytope with vertices ``v_1 … v_N`` (an icosahedron or a finer
geodesic polytope, scaled so that its inradius is 1). ``F`` (the rejectable forces) is
convex, so ``ρ v_j ∈ F`` for every ``j`` gives ``B(0, ρ) ⊂ ρP ⊂ F`` and ``ρ ≤ ρ*``; and
``ρ* ≤ (R/r) ρ_vertex`` with ``R/r`` the polytope's circumradius over its inradius. Each
``ρ v_j ∈ F`` is linear in its own recourse ``Δλ_j``: base balance
``J_s,bᵀ Δλ_j + ρ J_e,bᵀ v_j = 0``, torques ``Δτ_j = −(J_s,jᵀ Δλ_j + ρ J_e,jᵀ v_j)`` within
``−τ_max − τ ≤ Δτ_j ≤ τ_max − τ``, and ``a·(λ_c + Δλ_j,c) ≤ 0`` for every pyramid row.
It is not ordered with the affine SUF in general (the affine rule covers ``‖f‖ ≤ ρ`` with
one shared gain; here ``‖ρ v_j‖ = ρR``). Solved with HiGHS (scipy's ``linprog``).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from scipy.optimize import linprog
from scipy.spatial import ConvexHull

from surrogate.errors import InvalidConfig
from trajopt.model.kinematics import stance_jacobians
from trajopt.model.robots import Robot
from trajopt.model.state import StanceState
from trajopt.suf.program import face_margins
from trajopt.suf.validity import clipped_margins, state_pyramids, state_violations, torque_room


@dataclass(frozen=True)
class GeodesicPolytope:
    """Vertices of a polytope with inradius 1, and its circumradius ``R`` (= ``R/r``)."""

    vertices: np.ndarray
    circumradius: float


@lru_cache(maxsize=8)
def geodesic_polytope(subdivisions: int = 0) -> GeodesicPolytope:
    """The icosahedron (0: 12 vertices), or its geodesic subdivision (1: 42, 2: 162, …), inradius 1."""
    if subdivisions < 0:
        raise InvalidConfig(f"subdivisions must be >= 0, got {subdivisions}")
    t = (1 + 5**0.5) / 2
    points = [(-1, t, 0), (1, t, 0), (-1, -t, 0), (1, -t, 0), (0, -1, t), (0, 1, t), (0, -1, -t), (0, 1, -t),
              (t, 0, -1), (t, 0, 1), (-t, 0, -1), (-t, 0, 1)]  # fmt: skip
    V = np.array(points, float)
    V /= np.linalg.norm(V, axis=1, keepdims=True)
    faces = ConvexHull(V).simplices
    for _ in range(subdivisions):
        V, faces = _subdivide(V, faces)
    inradius = float(np.min(-ConvexHull(V).equations[:, 3]))  # facet offsets of unit normals
    return GeodesicPolytope(V / inradius, 1.0 / inradius)


def _subdivide(V: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Split every triangle in four; the new vertices are edge midpoints pushed onto the sphere."""
    points, index, out = list(V), {}, []

    def midpoint(a: int, b: int) -> int:
        key = (min(a, b), max(a, b))
        if key not in index:
            m = V[a] + V[b]
            index[key] = len(points)
            points.append(m / np.linalg.norm(m))
        return index[key]

    for a, b, c in faces:
        ab, bc, ca = midpoint(a, b), midpoint(b, c), midpoint(c, a)
        out += [(a, ab, ca), (b, bc, ab), (c, ca, bc), (ab, bc, ca)]
    return np.array(points), np.array(out)


DIRECTION_COUNTS = {12: 0, 42: 1, 162: 2, 642: 3}
"""Vertex counts of the geodesic polytopes and their subdivision level."""


@dataclass(frozen=True)
class VertexSufResult:
    """``ρ_vertex`` of one state: a certified lower bound of ρ*, with ``ρ* ≤ ratio · rho``."""

    rho: float
    status: str
    """``solved``, ``invalid_state``, or HiGHS' failure message."""
    directions: int
    ratio: float
    """``R/r`` of the polytope."""
    binding_direction: int
    """Index of the vertex whose constraints have the largest total dual (the worst direction)."""
    binding_rows: tuple[str, ...]
    """Rows active at the optimum for that direction (torque joints, pyramid faces, base)."""
    recourse: np.ndarray | None = None
    """(N, 3 n_c) the optimal ``Δλ_j`` of every vertex (stance contacts, in order)."""

    @property
    def ok(self) -> bool:
        """True when ``rho`` is a solved value."""
        return self.status == "solved"


def vertex_suf(robot: Robot, state: StanceState, directions: int = 12, frame: str | None = None
               ) -> VertexSufResult:  # fmt: skip
    """The vertex-rule bound ``ρ_vertex`` of ``state`` with an ``N``-vertex geodesic polytope."""
    if directions not in DIRECTION_COUNTS:
        raise InvalidConfig(f"directions must be one of {tuple(DIRECTION_COUNTS)}, got {directions}")
    poly = geodesic_polytope(DIRECTION_COUNTS[directions])
    pyramids = state_pyramids(robot, state)
    if state_violations(robot, state):
        return VertexSufResult(np.nan, "invalid_state", directions, poly.circumradius, -1, ())
    frame = frame or robot.spec.ee_frame
    jac = stance_jacobians(robot, robot.model.createData(), state.q, state.contacts, frame)
    nb, m, N = robot.n_base, 3 * len(state.contacts), directions
    Jsb, Jsj = jac.J_s[:, :nb], jac.J_s[:, nb:]
    Jeb, Jej = jac.J_e[:, :nb], jac.J_e[:, nb:]
    n = 1 + N * m  # x = [ρ, Δλ_1, …, Δλ_N]
    A_eq, A_ub, b_ub, names = [], [], [], []
    rows_pyr = np.zeros((5 * len(state.contacts), m))
    for c in range(len(state.contacts)):
        rows_pyr[5 * c : 5 * c + 5, 3 * c : 3 * c + 3] = pyramids[c]
    margins = clipped_margins(state, face_margins(pyramids, state.lam)).ravel()  # a·λ ≤ 0 ⇔ a·Δλ ≤ −a·λ
    room_up, room_down = torque_room(robot, state.tau)  # within the tolerance clipped at 0
    for j, v in enumerate(poly.vertices):
        cols = slice(1 + j * m, 1 + (j + 1) * m)
        if nb:
            block = np.zeros((nb, n))
            block[:, cols], block[:, 0] = Jsb.T, Jeb.T @ v
            A_eq.append(block)
        torque = np.zeros((robot.nj, n))  # Δτ = −(Jsjᵀ Δλ + ρ Jejᵀ v)
        torque[:, cols], torque[:, 0] = -Jsj.T, -(Jej.T @ v)
        A_ub += [torque, -torque]
        b_ub += [room_up, room_down]
        names += [f"d{j} torque+ {x}" for x in robot.actuated_joint_names]
        names += [f"d{j} torque- {x}" for x in robot.actuated_joint_names]
        friction = np.zeros((rows_pyr.shape[0], n))
        friction[:, cols] = rows_pyr
        A_ub.append(friction)
        b_ub.append(margins)
        names += [f"d{j} friction {c} row{k}" for c in state.contacts for k in range(5)]
    cost = np.zeros(n)
    cost[0] = -1.0
    bounds = [(0, None)] + [(None, None)] * (n - 1)
    eq = {"A_eq": np.vstack(A_eq), "b_eq": np.zeros(sum(a.shape[0] for a in A_eq))} if A_eq else {}
    res = linprog(cost, A_ub=np.vstack(A_ub), b_ub=np.concatenate(b_ub), bounds=bounds, method="highs", **eq)
    if res.status != 0:
        return VertexSufResult(np.nan, res.message, directions, poly.circumradius, -1, ())
    duals = -res.ineqlin.marginals  # ≥ 0 for active rows
    per_direction = len(names) // N
    weight = duals.reshape(N, per_direction).sum(axis=1)
    worst = int(np.argmax(weight))
    start = worst * per_direction
    active = tuple(names[start + i] for i in np.flatnonzero(duals[start : start + per_direction] > 1e-9))
    recourse = res.x[1:].reshape(N, m)
    return VertexSufResult(float(res.x[0]), "solved", directions, poly.circumradius, worst, active, recourse)
