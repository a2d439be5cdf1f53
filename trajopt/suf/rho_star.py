"""The true SUF ρ* (DESIGN §3.2): certified bounds by iterative polytope approximation.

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

import highspy
import numpy as np
import scipy.sparse as sp
from highspy._core import _Highs
from scipy.spatial import ConvexHull

from trajopt.defaults import DEFAULTS
from trajopt.model.friction import FACE_NAMES
from trajopt.model.kinematics import stance_jacobians
from trajopt.model.robots import Robot
from trajopt.model.state import StanceState, make_state
from trajopt.suf.program import face_margins
from trajopt.suf.validity import clipped_margins, state_pyramids, state_violations, torque_room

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
    binding: tuple[str, ...] = ()
    """Rows (``torque JOINT``, ``friction CONTACT FACE``) that limit ``h_F`` in the worst direction."""
    cold_restarts: int = 0
    """LPs whose warm start failed and that were solved again from scratch."""

    @property
    def ok(self) -> bool:
        """True when the bounds are certified within the tolerance."""
        return self.status == "converged"


class RadialLP:
    """``h_F(u)`` for one state: one HiGHS model, only the ``t`` column changes with ``u``.

    Variables ``z = (t, Δλ)``, maximise ``t``. Rows: joint torques
    ``Δτ = −(J_s,jᵀ Δλ + t J_e,jᵀ u) ∈ [τ_L − τ, τ_U − τ]``, the pyramids of the perturbed
    forces ``P (λ + Δλ) ≤ 0`` and the base balance ``J_s,bᵀ Δλ + t J_e,bᵀ u = 0``. Each
    query re-solves warm from the last basis (dual simplex); a query whose warm start ends
    in another status than optimal is solved once more from scratch (``cold_restarts``).
    """

    def __init__(self, robot: Robot, state: StanceState, frame: str):
        data = robot.model.createData()
        jac = stance_jacobians(robot, data, state.q, state.contacts, frame)
        nb, nj, n_lam = robot.n_base, robot.nj, 3 * len(state.contacts)
        self.Je = np.vstack([jac.J_e[:, nb:].T, jac.J_e[:, :nb].T])  # rows: torques, then base
        Js = np.vstack([jac.J_s[:, nb:].T, jac.J_s[:, :nb].T])
        P = state_pyramids(robot, state)
        G = sp.block_diag(list(P)).toarray() if n_lam else np.zeros((0, 0))
        n_pyr = G.shape[0]
        inf = highspy.kHighsInf
        A = np.zeros((nj + nb + n_pyr, 1 + n_lam))
        A[: nj + nb, 0] = 1.0  # placeholder: the t column is set per query
        A[: nj + nb, 1:] = Js
        A[nj + nb :, 1:] = G
        room_up, room_down = torque_room(robot, state.tau)  # margins within the tolerance clipped at 0
        margins = clipped_margins(state, face_margins(P, state.lam)).ravel() if n_lam else []
        lower = np.r_[-room_up, np.zeros(nb), np.full(n_pyr, -inf)]
        upper = np.r_[room_down, np.zeros(nb), margins]
        self.rows = np.arange(nj + nb)
        self.row_names = (
            [f"torque {j}" for j in robot.actuated_joint_names]
            + [""] * nb
            + [f"friction {c} {FACE_NAMES[k]}" for c in state.contacts for k in range(P.shape[1])]
        )
        self.highs = _highs_model(A, lower, upper, np.r_[-1.0, np.zeros(n_lam)], RADIUS_CAP)
        self.cold_restarts = 0

    def radius(self, u: np.ndarray) -> tuple[float, str]:
        """``h_F(u)`` (capped at :data:`RADIUS_CAP`) and the LP status; then :meth:`binding` is valid."""
        column = self.Je @ u
        for i, v in zip(self.rows, column, strict=True):
            self.highs.changeCoeff(int(i), 0, float(v))
        self.highs.run()
        status = self.highs.getModelStatus()
        if status != highspy.HighsModelStatus.kOptimal:  # the warm start stalled: once more from scratch
            self.cold_restarts += 1
            self.highs.clearSolver()
            self.highs.run()
            status = self.highs.getModelStatus()
        if status != highspy.HighsModelStatus.kOptimal:
            return float("nan"), self.highs.modelStatusToString(status)
        return float(self.highs.getSolution().col_value[0]), "optimal"

    def binding(self) -> tuple[str, ...]:
        """Torque and friction rows with a non-zero dual at the last solution (the limits of ``h_F(u)``)."""
        dual = np.abs(np.asarray(self.highs.getSolution().row_dual))
        scale = max(1.0, float(dual.max(initial=0.0)))
        return tuple(n for n, d in zip(self.row_names, dual, strict=True) if n and d > 1e-9 * scale)


def _highs_model(A: np.ndarray, row_lower, row_upper, cost, t_cap: float) -> _Highs:
    """A silent HiGHS model ``min costᵀz, row_lower ≤ A z ≤ row_upper, 0 ≤ t ≤ t_cap``, z free otherwise."""
    inf = highspy.kHighsInf
    csc = sp.csc_matrix(A)
    lp = highspy.HighsLp()
    lp.num_col_, lp.num_row_ = A.shape[1], A.shape[0]
    lp.col_cost_ = np.asarray(cost, float)
    lp.col_lower_ = np.r_[0.0, np.full(A.shape[1] - 1, -inf)]
    lp.col_upper_ = np.r_[t_cap, np.full(A.shape[1] - 1, inf)]
    lp.row_lower_, lp.row_upper_ = np.asarray(row_lower, float), np.asarray(row_upper, float)
    lp.a_matrix_.format_ = highspy.MatrixFormat.kColwise
    lp.a_matrix_.num_col_, lp.a_matrix_.num_row_ = A.shape[1], A.shape[0]
    lp.a_matrix_.start_, lp.a_matrix_.index_, lp.a_matrix_.value_ = csc.indptr, csc.indices, csc.data
    highs = _Highs()  # the bare core: the Python wrapper prints a banner and adds callbacks
    highs.setOptionValue("output_flag", False)
    highs.setOptionValue("presolve", "off")
    highs.passModel(lp)
    return highs


_AXES = np.vstack([np.eye(3), -np.eye(3)])


def true_suf_of_state(
    robot: Robot,
    state: StanceState,
    tol: float = DEFAULTS.rho_star_tol,
    max_lps: int = DEFAULTS.rho_star_max_lps,
    frame: str | None = None,
) -> TrueSufResult:
    """Certified bounds of ρ* at a validated state (see the module docstring)."""
    start = time.perf_counter()
    frame = frame or robot.spec.ee_frame
    violations = state_violations(robot, state)
    if violations:
        nan3 = np.full(3, np.nan)
        return TrueSufResult(np.nan, np.nan, "invalid_state", 0, np.zeros((0, 3)), nan3,
                             time.perf_counter() - start, violations=violations)  # fmt: skip
    lp = RadialLP(robot, state, frame)
    dirs, radii, capped, binding = [], [], 0, ()

    def query(u):
        nonlocal capped, binding
        r, status = lp.radius(u)
        if not np.isfinite(r):
            return status
        capped += r >= RADIUS_CAP * (1 - 1e-9)
        if not radii or r < min(radii):
            binding = lp.binding()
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
                         capped=int(capped), binding=binding, cold_restarts=lp.cold_restarts)  # fmt: skip


def _failed(message: str, lps: int, start: float) -> TrueSufResult:
    nan3, elapsed = np.full(3, np.nan), time.perf_counter() - start
    return TrueSufResult(np.nan, np.nan, "lp_failed", lps, np.zeros((0, 3)), nan3, elapsed, 0, (message,))


def true_suf(
    robot: Robot, q, tau, lam=None, contacts=None, mu=None, normals=None, frame=None,
    tol: float = DEFAULTS.rho_star_tol,
    max_lps: int = DEFAULTS.rho_star_max_lps,
) -> TrueSufResult:  # fmt: skip
    """ρ* bounds of the state ``(q, τ, λ)``; the state arguments of :func:`~trajopt.suf.affine.affine_suf`."""
    state = make_state(robot, q, tau, lam, contacts, mu, normals)
    return true_suf_of_state(robot, state, tol, max_lps, frame)


def true_suf_many(
    robot: Robot, states, tol: float = DEFAULTS.rho_star_tol, max_lps: int = DEFAULTS.rho_star_max_lps
) -> list[TrueSufResult]:
    """:func:`true_suf_of_state` of each state, in order."""
    return [true_suf_of_state(robot, s, tol, max_lps) for s in states]


def true_suf_bounds(robot: Robot, states, tol: float = DEFAULTS.rho_star_tol) -> np.ndarray:
    """(n, 2) certified ``lower, upper`` of each state; NaN where ρ* did not converge."""
    res = true_suf_many(robot, states, tol)
    return np.array([(r.lower, r.upper) if r.ok else (np.nan, np.nan) for r in res]).reshape(-1, 2)
