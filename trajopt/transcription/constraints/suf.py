"""The affine-SUF constraints of one knot, for the exact bilevel objective (``docs/DESIGN.md`` §3.1, §4)."""

from __future__ import annotations

import casadi as ca
import numpy as np

from trajopt.model.symbolic import SymbolicRobot
from trajopt.transcription.constraints.contacts import pyramid_rows_sym


def suf_constraints(sym: SymbolicRobot, contacts, normals: np.ndarray, mu: float, frame: str) -> ca.Function:
    """§3.1 at one knot, in squared form (NLP Problem 3; the choice is in ``docs/DESIGN.md`` §6).

    Rows: base equalities (6·3, = 0), then per joint ``‖K̄_τ[i]‖² − (τ_U − τ_i)²`` and
    ``‖K̄_τ[i]‖² − (τ_i − τ_L)²`` (≤ 0), then per side face ``‖aᵀK̄_λ,c‖² − (a·λ_c)²`` (≤ 0;
    ``a·λ_c ≤ 0`` is the pyramid constraint). The unilateral rows are implied (see
    :mod:`trajopt.suf.program`). ``K`` is ``vec(K̄_λ)`` column-major, (3 n_c) × 3.
    """
    robot = sym.robot
    nc, nb = len(contacts), robot.n_base
    q, tau = ca.SX.sym("q", sym.nq), ca.SX.sym("tau", robot.nj)
    lam, rho, K = ca.SX.sym("lam", 3 * nc), ca.SX.sym("rho", 1), ca.SX.sym("K", 9 * nc)
    placements = sym.placements(q)
    J_s = sym.contact_jacobian(q, contacts, placements)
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
