"""The affine-SUF constraints of one knot, for the exact bilevel objective (``docs/DESIGN.md`` §3.1, §4)."""

from __future__ import annotations

import casadi as ca
import numpy as np

from surrogate.errors import InvalidTask
from trajopt.model.symbolic import SymbolicRobot
from trajopt.transcription.constraints.contacts import contact_inputs, pyramid_rows_sym

CONE_FORMS = ("squared", "norm")
"""How a cone ``‖x‖ ≤ t`` of §3.1 is written inside the NLP (``docs/DESIGN.md`` §4.2, §6)."""

NORM_SMOOTHING = 1e-3
"""ε of the ``norm`` form ``√(‖x‖² + ε²) ≤ t`` [N·m for a joint row, N for a face row]."""


def cone_rows(x_sq, t, form: str):
    """``‖x‖ ≤ t`` as a row ``≤ 0``, from ``x_sq = ‖x‖²``.

    ``squared``: ``x_sq − t²``, with ``t ≥ 0`` imposed elsewhere. ``norm``: ``√(x_sq + ε²) − t``,
    convex in ``(x, t)``, smooth at ``x = 0``, and at most ε tighter than the cone, so ρ stays a
    certified lower bound.
    """
    if form == "squared":
        return x_sq - t**2
    if form == "norm":
        return ca.sqrt(x_sq + NORM_SMOOTHING**2) - t
    raise InvalidTask(f"cone form must be one of {CONE_FORMS}, got {form!r}")


def suf_constraints(sym: SymbolicRobot, contacts, normals: np.ndarray | None, mu: float | None, frame: str,
                    form: str = "squared") -> ca.Function:  # fmt: skip
    """§3.1 at one knot (NLP Problem 3; the forms are in ``docs/DESIGN.md`` §4.2 and §6).

    Rows: base equalities (6·3, = 0), then per joint the cones ``‖K̄_τ[i]‖ ≤ τ_U − τ_i`` and
    ``‖K̄_τ[i]‖ ≤ τ_i − τ_L``, then per side face ``‖aᵀK̄_λ,c‖ ≤ −a·λ_c`` (``a·λ_c ≤ 0`` is the
    pyramid constraint), each written by :func:`cone_rows` (≤ 0). The unilateral rows are
    implied (see :mod:`trajopt.suf.program`). ``K`` is ``vec(K̄_λ)`` column-major, (3 n_c) × 3.
    """
    robot = sym.robot
    nc, nb = len(contacts), robot.n_base
    normals, mu, extra = contact_inputs(nc, normals, mu)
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
    torque = ca.vertcat(cone_rows(sq, hi - tau, form), cone_rows(sq, hi + tau, form))
    faces = []
    for c in range(nc):
        A = pyramid_rows_sym(q, normals[c], mu, robot.spec.floating_base)
        for k in range(4):
            a = A[k, :].T
            spread = ca.sumsqr(a.T @ Kbar[3 * c : 3 * c + 3, :])
            faces.append(cone_rows(spread, -ca.dot(a, lam[3 * c : 3 * c + 3]), form))
    g = ca.vertcat(*base, torque, *faces)
    return ca.Function("suf", [q, tau, lam, rho, K, *extra], [g])
