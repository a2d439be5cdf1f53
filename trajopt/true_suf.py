"""The true SUF ρ* (SPEC §3.2): certified bounds by iterative polytope approximation.

``F`` is the set of EE forces the robot can reject at a state with *any* reaction
``(Δλ, Δτ)`` (not only a linear one): base rows balance, torques stay within limits and
forces within their pyramids. ``h_F(u) = max{t : t·u ∈ F}`` is one LP. The boundary
points found so far span an inner hull inside ``F``; its distance from 0 to the nearest
facet is a lower bound of ``ρ* = min_u h_F(u)``, and every queried ``h_F(u_j)`` is an
upper bound. The next query is the outward normal of the nearest inner facet.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import scipy.optimize as opt
import scipy.sparse as sp
from scipy.spatial import ConvexHull

from trajopt.kinematics import stance_jacobians
from trajopt.robots import Robot
from trajopt.state import StanceState, make_state
from trajopt.suf import state_pyramids, state_violations

RADIUS_CAP = 1e5
"""[N] A direction with no limit below this is capped here (reported in ``capped``)."""


@dataclass(frozen=True)
class TrueSufResult:
    """Certified bounds ``lower ≤ ρ* ≤ upper`` of the true SUF of one state."""

    lower: float
    upper: float
    status: str
    """``converged``, ``max_lps`` (bounds valid, gap above tol), ``invalid_state`` or ``lp_failed``."""
    lps: int
    points: np.ndarray
    """(n, 3) boundary points of F found (the inner hull's vertices)."""
    worst_direction: np.ndarray
    """Unit direction of the smallest queried ``h_F``."""
    wall_time: float
    capped: int = 0
    violations: tuple[str, ...] = ()

    @property
    def ok(self) -> bool:
        """True when the bounds are certified within the tolerance."""
        return self.status == "converged"


class _RadialLP:
    """``h_F(u)`` for one state: the LP data that does not depend on ``u``, built once."""

    def __init__(self, robot: Robot, state: StanceState, frame: str):
        data = robot.model.createData()
        jac = stance_jacobians(robot, data, state.q, state.contacts, frame)
        nb, n_lam = robot.n_base, 3 * len(state.contacts)
        self.Je_b, self.Je_j = jac.J_e[:, :nb].T, jac.J_e[:, nb:].T
        Js_b, Js_j = jac.J_s[:, :nb].T, jac.J_s[:, nb:].T
        P = state_pyramids(robot, state)
        G = sp.block_diag(list(P), format="csr") if n_lam else sp.csr_matrix((0, 0))
        # variables z = (t, Δλ); maximise t
        self.c = np.r_[-1.0, np.zeros(n_lam)]
        self.Js_b, self.Js_j, self.G = Js_b, Js_j, G
        self.tau_hi = robot.tau_max - state.tau
        self.tau_lo = -robot.tau_max - state.tau
        self.pyr_rhs = -(G @ state.lam) if n_lam else np.zeros(0)
        self.n_lam = n_lam

    def radius(self, u: np.ndarray) -> tuple[float, str]:
        """``h_F(u)`` (capped at :data:`RADIUS_CAP`) and the LP status."""
        col_b, col_j = self.Je_b @ u, self.Je_j @ u
        # Δτ = −(J_s,jᵀ Δλ + t J_e,jᵀ u) within [τ_L − τ, τ_U − τ]
        A_tau = np.hstack([col_j[:, None], self.Js_j]) if self.n_lam else col_j[:, None]
        A_ub = [A_tau, -A_tau]
        b_ub = [-self.tau_lo, self.tau_hi]
        if self.n_lam:
            A_ub.append(np.hstack([np.zeros((self.G.shape[0], 1)), self.G.toarray()]))
            b_ub.append(self.pyr_rhs)
        A_eq = np.hstack([col_b[:, None], self.Js_b]) if col_b.size else None
        b_eq = np.zeros(col_b.size) if col_b.size else None
        bounds = [(0, RADIUS_CAP)] + [(None, None)] * self.n_lam
        res = opt.linprog(self.c, A_ub=np.vstack(A_ub), b_ub=np.concatenate(b_ub), A_eq=A_eq, b_eq=b_eq,
                          bounds=bounds, method="highs")  # fmt: skip
        if res.status != 0:
            return float("nan"), res.message
        return float(res.x[0]), "optimal"


_AXES = np.vstack([np.eye(3), -np.eye(3)])


def true_suf_of_state(
    robot: Robot, state: StanceState, tol: float = 0.05, max_lps: int = 200, frame: str | None = None
) -> TrueSufResult:
    """Certified bounds of ρ* at a validated state (see the module docstring)."""
    start = time.perf_counter()
    frame = frame or robot.spec.ee_frame
    violations = state_violations(robot, state)
    if violations:
        nan3 = np.full(3, np.nan)
        return TrueSufResult(np.nan, np.nan, "invalid_state", 0, np.zeros((0, 3)), nan3,
                             time.perf_counter() - start, violations=violations)  # fmt: skip
    lp = _RadialLP(robot, state, frame)
    dirs, radii, capped = [], [], 0

    def query(u):
        nonlocal capped
        r, status = lp.radius(u)
        if not np.isfinite(r):
            return status
        capped += r >= RADIUS_CAP * (1 - 1e-9)
        dirs.append(u)
        radii.append(r)
        return None

    for u in _AXES:
        failure = query(u)
        if failure:
            return _failed(failure, len(dirs), start)
    lower, status = 0.0, "max_lps"
    while len(radii) < max_lps:
        upper = float(min(radii))
        if upper <= tol:
            lower, status = 0.0, "converged"
            break
        points = np.array(dirs) * np.array(radii)[:, None]
        hull = ConvexHull(points)
        offsets = hull.equations[:, 3]
        nearest = int(np.argmax(offsets))
        lower = max(0.0, float(-offsets[nearest]))
        if upper - lower <= tol:
            status = "converged"
            break
        failure = query(hull.equations[nearest, :3].copy())
        if failure:
            return _failed(failure, len(dirs), start)
    upper = float(min(radii))
    return TrueSufResult(lower, upper, status, len(radii), np.array(dirs) * np.array(radii)[:, None],
                         np.array(dirs[int(np.argmin(radii))]), time.perf_counter() - start,
                         capped=int(capped))  # fmt: skip


def _failed(message: str, lps: int, start: float) -> TrueSufResult:
    nan3, elapsed = np.full(3, np.nan), time.perf_counter() - start
    return TrueSufResult(np.nan, np.nan, "lp_failed", lps, np.zeros((0, 3)), nan3, elapsed, 0, (message,))


def true_suf(
    robot: Robot, q, tau, lam=None, contacts=None, mu=None, normals=None, frame=None, tol: float = 0.05,
    max_lps: int = 200,
) -> TrueSufResult:  # fmt: skip
    """ρ* bounds of the state ``(q, τ, λ)``, with the state arguments of :func:`~trajopt.suf.affine_suf`."""
    state = make_state(robot, q, tau, lam, contacts, mu, normals)
    return true_suf_of_state(robot, state, tol, max_lps, frame)


def true_suf_many(robot: Robot, states, tol: float = 0.05, max_lps: int = 200) -> list[TrueSufResult]:
    """:func:`true_suf_of_state` of each state, in order."""
    return [true_suf_of_state(robot, s, tol, max_lps) for s in states]
