"""Static-equilibrium states: contact forces that balance gravity, then torques (DESIGN §1–2).

With ``v = v̇ = 0`` the equations of motion read ``g(q) = Sᵀτ + J_sᵀλ``. The base rows fix
``λ`` up to the internal forces; the default picks the minimum-norm ``λ`` inside the
pyramids (a small QP), then ``τ = g_j(q) − J_s,jᵀ λ`` by inverse dynamics.

:func:`contact_equilibrium` does the same for a moving state: the base rows of
``M(q)v̇ + h(q, v) = Sᵀτ + J_sᵀλ`` (DESIGN §1) fix ``λ``, the joint rows give ``τ``.
"""

from __future__ import annotations

import clarabel
import numpy as np
import scipy.sparse as sp

from surrogate.errors import EquilibriumInfeasible, InvalidConfig, InvalidState
from trajopt.model.conic import solve_conic
from trajopt.model.friction import contact_pyramids
from trajopt.model.kinematics import inverse_dynamics, stance_jacobians
from trajopt.model.robots import Robot
from trajopt.model.state import StanceState, make_state


def static_equilibrium(
    robot: Robot,
    q,
    contacts: tuple[str, ...] | None = None,
    mu: float | None = None,
    normals=None,
    margin: float = 1e-6,
) -> StanceState:
    """Minimum-norm contact forces and the torques that hold ``q`` still (see :func:`contact_equilibrium`)."""
    return contact_equilibrium(robot, q, None, None, contacts, mu, normals, margin)


def contact_equilibrium(
    robot: Robot,
    q,
    v=None,
    a=None,
    contacts: tuple[str, ...] | None = None,
    mu: float | None = None,
    normals=None,
    margin: float = 1e-6,
    method: str = "auto",
) -> StanceState:
    """Minimum-norm contact forces and the torques that realise ``(q, v, v̇)``; zeros by default.

    Every pyramid row holds with ``a·λ_c ≤ −margin`` [N], so that solver round-off never
    leaves a force on the wrong side of a face.

    ``method='auto'`` first takes the closed-form minimum-norm solution of the base rows
    alone; when it lies strictly inside every pyramid it *is* the QP's solution (no
    inequality is active), so the QP is skipped. Otherwise, or with ``method='qp'``,
    Clarabel solves the QP.

    Raises :class:`EquilibriumInfeasible` when no forces inside the pyramids balance
    gravity and inertia (for example, the centre of mass outside the support polygon).
    """
    nc = len(robot.spec.contact_frames if contacts is None else contacts)
    blank = make_state(robot, q, np.zeros(robot.nj), np.zeros(3 * nc), contacts, mu, normals)
    if nc == 0 and robot.spec.floating_base:
        raise EquilibriumInfeasible("a floating-base robot with no contact cannot stand still")
    data = robot.model.createData()
    nv = robot.model.nv
    v = np.zeros(nv) if v is None else np.asarray(v, float)
    a = np.zeros(nv) if a is None else np.asarray(a, float)
    if v.shape != (nv,) or a.shape != (nv,) or not (np.all(np.isfinite(v)) and np.all(np.isfinite(a))):
        raise InvalidState(f"v and a must be finite arrays of length {nv}")
    bias = inverse_dynamics(robot, data, blank.q, v, a, np.zeros((0, nv)), np.zeros(0))
    J_s = stance_jacobians(robot, data, blank.q, blank.contacts, robot.spec.ee_frame).J_s
    nb = robot.n_base
    lam = np.zeros(3 * nc)
    if method not in ("auto", "qp"):
        raise InvalidConfig(f"method must be 'auto' or 'qp', got {method!r}")
    inside = False
    if nc:
        P = contact_pyramids(blank.q, robot.spec.floating_base, blank.normals, blank.mu)
        if method == "auto" and nb:
            lam, inside = _free_minimum_norm(J_s[:, :nb].T, bias[:nb], P, margin)
    if nc and not inside:
        pyramids = list(P)
        G = sp.block_diag(pyramids, format="csc")
        A = sp.vstack([sp.csc_matrix(J_s[:, :nb].T), G], format="csc")
        b = np.concatenate([bias[:nb], np.full(5 * nc, -margin)])
        cones = [clarabel.ZeroConeT(nb), clarabel.NonnegativeConeT(5 * nc)]
        sol = solve_conic(sp.identity(3 * nc, format="csc"), np.zeros(3 * nc), A, b, cones)
        if not sol.converged:
            raise EquilibriumInfeasible(
                f"no contact forces in the pyramids (mu={blank.mu}) balance gravity and inertia with "
                f"contacts {blank.contacts}: solver status {sol.status}"
            )
        lam = sol.x
    tau = inverse_dynamics(robot, data, blank.q, v, a, J_s, lam)[nb:]
    return make_state(robot, blank.q, tau, lam, blank.contacts, blank.mu, blank.normals)


def _free_minimum_norm(A: np.ndarray, b: np.ndarray, P: np.ndarray, margin: float) -> tuple[np.ndarray, bool]:
    """``argmin ‖λ‖ s.t. A λ = b`` and whether it satisfies the equality and every pyramid row with margin."""
    lam = np.linalg.pinv(A) @ b
    balanced = np.abs(A @ lam - b).max() <= 1e-9 * max(1.0, np.abs(b).max())
    inside = float(np.einsum("cfk,ck->cf", P, lam.reshape(-1, 3)).max()) <= -margin
    return lam, bool(balanced and inside)


def static_residual(robot: Robot, state: StanceState) -> float:
    """The largest |g(q) − Sᵀτ − J_sᵀλ| [N, N·m]: zero for a state in static equilibrium (v = v̇ = 0).

    A state with another residual is moving: its forces give it accelerations, which the SUF
    keeps unchanged (DESIGN §3). Without a ``v̇`` to explain it, the state is flagged.
    """
    data = robot.model.createData()
    J_s = stance_jacobians(robot, data, state.q, state.contacts, robot.spec.ee_frame).J_s
    nv = robot.model.nv
    generalised = np.r_[np.zeros(robot.n_base), state.tau]
    return float(np.abs(inverse_dynamics(robot, data, state.q, np.zeros(nv), np.zeros(nv), J_s, state.lam)
                        - generalised).max())  # fmt: skip
