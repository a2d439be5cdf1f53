"""The vertex-rule constraints of one knot, for the ``suf-vertex`` objective (``docs/DESIGN.md`` §3.4, §4)."""

from __future__ import annotations

import casadi as ca
import numpy as np

from trajopt.model.symbolic import SymbolicRobot
from trajopt.transcription.constraints.contacts import contact_inputs, pyramid_rows_sym


def vertex_constraints(sym: SymbolicRobot, contacts, normals: np.ndarray | None, mu: float | None, frame: str,
                       vertices: np.ndarray) -> ca.Function:  # fmt: skip
    """``ρ v_j ∈ F`` for every vertex ``v_j``, each with its own recourse ``Δλ_j`` (§3.4).

    Inputs ``q, τ, λ`` (3 n_c), ``ρ``, ``D`` (3 n_c · N: the ``Δλ_j`` stacked, direction-major).
    Outputs: base balance ``J_s,bᵀΔλ_j + ρ J_e,bᵀ v_j`` (= 0), the total torque
    ``τ − J_s,jᵀΔλ_j − ρ J_e,jᵀ v_j`` (within ``±τ_max``), and the pyramid rows
    side faces ``A_c(λ_c + Δλ_j,c)`` (≤ 0; the four imply the unilateral row, since
    μ > 0); each is (rows × N) flattened column by column.
    All three are bilinear in ``(q, ρ, Δλ)``: no norm, so no square root to smooth.
    """
    robot = sym.robot
    nc, nb, N = len(contacts), robot.n_base, len(vertices)
    normals, mu, extra = contact_inputs(nc, normals, mu)
    m = 3 * nc
    q, tau = ca.SX.sym("q", sym.nq), ca.SX.sym("tau", robot.nj)
    lam, rho, D = ca.SX.sym("lam", m), ca.SX.sym("rho", 1), ca.SX.sym("D", m * N)
    placements = sym.placements(q)
    J_s = sym.contact_jacobian(q, contacts, placements)
    J_e = sym.frame_jacobian(q, frame, placements)
    Dm = ca.reshape(D, m, N)
    Vt = ca.DM(np.asarray(vertices, float).T)  # 3 × N
    base = ca.vec(J_s[:, :nb].T @ Dm + rho * (J_e[:, :nb].T @ Vt)) if nb else ca.SX.zeros(0, 1)
    torque = ca.vec(ca.repmat(tau, 1, N) - J_s[:, nb:].T @ Dm - rho * (J_e[:, nb:].T @ Vt))
    pyramids = [pyramid_rows_sym(q, normals[c], mu, robot.spec.floating_base) for c in range(nc)]
    total = ca.repmat(lam, 1, N) + Dm
    friction = ca.vec(ca.vertcat(*[pyramids[c][:4, :] @ total[3 * c : 3 * c + 3, :] for c in range(nc)]))
    return ca.Function("vertex", [q, tau, lam, rho, D, *extra], [base, torque, friction])
