"""Per-knot CasADi functions of the transcription (SPEC §4), one constraint family each.

Each factory returns a named SX ``casadi.Function`` of one knot's variables; the problem
builder maps it over the knots that need it. Built once per (robot, contact set, task).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from trajopt.symbolic import SymbolicRobot


def _sym(name: str, n: int) -> ca.SX:
    return ca.SX.sym(name, n)


def _selection_T(sym: SymbolicRobot, tau):
    """``Sᵀ τ``: zeros on the base rows."""
    nb = sym.nv - tau.shape[0]
    return ca.vertcat(ca.SX.zeros(nb), tau)


def _contact_jacobian(sym: SymbolicRobot, q, contacts, placements):
    rows = [sym.frame_jacobian(q, c, placements) for c in contacts]
    return ca.vertcat(*rows) if rows else ca.SX.zeros(0, sym.nv)


def dynamics_defect(
    sym: SymbolicRobot, contacts: tuple[str, ...], h: float, kind: str = "inverse"
) -> ca.Function:
    """Dynamics and configuration defects of one interval (SPEC §4).

    ``inverse``: ``ID(q_k, v_k, v̇_k, λ_k) − Sᵀτ_k`` with ``v̇_k = (v_{k+1} − v_k)/h``;
    ``forward``: ``v_{k+1} − v_k − h FD(q_k, v_k, τ_k, λ_k)``, FD by the symbolic ABA.
    Both add ``q_{k+1} − q_k ⊕ h v_{k+1}``.
    """
    q, q1 = _sym("q", sym.nq), _sym("q1", sym.nq)
    v, v1 = _sym("v", sym.nv), _sym("v1", sym.nv)
    tau, lam = _sym("tau", sym.robot.nj), _sym("lam", 3 * len(contacts))
    J_s = _contact_jacobian(sym, q, contacts, sym.placements(q))
    if kind == "inverse":
        dyn = sym.rnea(q, v, (v1 - v) / h) - J_s.T @ lam - _selection_T(sym, tau)
    elif kind == "forward":
        dyn = v1 - v - h * sym.aba(q, v, _selection_T(sym, tau) + J_s.T @ lam)
    else:
        raise ValueError(f"dynamics must be 'inverse' or 'forward', got {kind!r}")
    manifold = q1 - sym.integrate(q, h * v1)
    return ca.Function(f"{kind}_defect", [q, v, q1, v1, tau, lam], [ca.vertcat(dyn, manifold)])


def base_heading_sym(q):
    """Base x-axis in the world from the quaternion (the pyramid reference, SPEC §2)."""
    x, y, z, w = q[3], q[4], q[5], q[6]
    return ca.vertcat(1 - 2 * (y * y + z * z), 2 * (x * y + w * z), 2 * (x * z - w * y))


def pyramid_rows_sym(q, normal: np.ndarray, mu: float, floating_base: bool):
    """(5, 3) pyramid rows whose tangent follows the base heading (as ``friction.contact_pyramids``)."""
    n = ca.DM(normal / np.linalg.norm(normal))
    ref = base_heading_sym(q) if floating_base else ca.DM([1.0, 0.0, 0.0])
    t = ref - ca.dot(ref, n) * n
    t = t / ca.norm_2(t)
    b = ca.cross(n, t)
    c = mu / np.sqrt(2.0)
    return ca.horzcat(t - c * n, -t - c * n, b - c * n, -b - c * n, -n).T


def contact_constraints(sym: SymbolicRobot, contacts, normals: np.ndarray, mu: float) -> ca.Function:
    """Pyramid rows ``A_c λ_c`` (≤ 0) of every contact, 5 each."""
    q, lam = _sym("q", sym.nq), _sym("lam", 3 * len(contacts))
    rows = [
        pyramid_rows_sym(q, normals[c], mu, sym.robot.spec.floating_base) @ lam[3 * c : 3 * c + 3]
        for c in range(len(contacts))
    ]
    return ca.Function("pyramids", [q, lam], [ca.vertcat(*rows)])


def frame_positions(sym: SymbolicRobot, frames: tuple[str, ...]) -> ca.Function:
    """World positions of several frames, stacked."""
    q = _sym("q", sym.nq)
    placements = sym.placements(q)
    out = []
    for f in frames:
        frame = sym.robot.model.frames[sym.robot.frame_id(f)]
        R_j, p_j = placements[frame.parentJoint]
        out.append(p_j + R_j @ ca.DM(np.array(frame.placement.translation)))
    return ca.Function("positions", [q], [ca.vertcat(*out)])


def ee_pose_error(sym: SymbolicRobot, frame: str, R_target: np.ndarray) -> ca.Function:
    """EE position and orientation error ``vee(R_tᵀR − RᵀR_t)/2`` (zero at ``R = R_t``)."""
    q = _sym("q", sym.nq)
    R, p = sym.frame_placement(q, frame)
    E = ca.DM(R_target).T @ R
    err = 0.5 * ca.vertcat(E[2, 1] - E[1, 2], E[0, 2] - E[2, 0], E[1, 0] - E[0, 1])
    return ca.Function("ee_pose", [q], [p, err])


def suf_constraints(sym: SymbolicRobot, contacts, normals: np.ndarray, mu: float, frame: str) -> ca.Function:
    """SPEC §3.1 at one knot, in squared form, for the exact bilevel objective (NLP Problem 3).

    Rows: base equalities (6·3, = 0), then per joint ``‖K̄_τ[i]‖² − (τ_U − τ_i)²`` and
    ``‖K̄_τ[i]‖² − (τ_i − τ_L)²`` (≤ 0), then per side face ``‖aᵀK̄_λ,c‖² − (a·λ_c)²`` (≤ 0;
    ``a·λ_c ≤ 0`` is the pyramid constraint). The unilateral rows are implied (see
    ``suf_problem``). ``K`` is ``vec(K̄_λ)`` column-major, (3 n_c) × 3.
    """
    robot = sym.robot
    nc, nb = len(contacts), robot.n_base
    q, tau = _sym("q", sym.nq), _sym("tau", robot.nj)
    lam, rho, K = _sym("lam", 3 * nc), _sym("rho", 1), _sym("K", 9 * nc)
    placements = sym.placements(q)
    J_s = _contact_jacobian(sym, q, contacts, placements)
    J_e = sym.frame_jacobian(q, frame, placements)
    Kbar = ca.reshape(K, 3 * nc, 3)
    base = []
    if nb:
        base = [ca.vec(J_s[:, :nb].T @ Kbar + rho * J_e[:, :nb].T)]
    K_tau = -(J_s[:, nb:].T @ Kbar + rho * J_e[:, nb:].T)
    sq = ca.sum2(K_tau * K_tau)
    hi = ca.DM(robot.tau_max)
    torque = ca.vertcat(sq - (hi - tau) ** 2, sq - (hi + tau) ** 2)
    faces = []
    for c in range(nc):
        A = pyramid_rows_sym(q, normals[c], mu, robot.spec.floating_base)
        for k in range(4):
            a = A[k, :].T
            faces.append(ca.sumsqr(a.T @ Kbar[3 * c : 3 * c + 3, :]) - ca.dot(a, lam[3 * c : 3 * c + 3]) ** 2)
    g = ca.vertcat(*base, torque, *faces)
    return ca.Function("suf", [q, tau, lam, rho, K], [g])
