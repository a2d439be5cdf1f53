"""Dynamics and configuration defects of one interval (``docs/DESIGN.md`` §4)."""

from __future__ import annotations

import casadi as ca

from surrogate.errors import InvalidConfig
from trajopt.model.symbolic import SymbolicRobot
from trajopt.transcription.builder import Context

DYNAMICS = ("inverse", "forward")


def selection_T(sym: SymbolicRobot, tau):
    """``Sᵀ τ``: zeros on the base rows."""
    nb = sym.nv - tau.shape[0]
    return ca.vertcat(ca.SX.zeros(nb), tau)


def dynamics_defect(
    sym: SymbolicRobot, contacts: tuple[str, ...], h: float | None, kind: str = "inverse"
) -> ca.Function:
    """Dynamics and configuration defects of one interval.

    ``inverse``: ``ID(q_k, v_k, v̇_k, λ_k) − Sᵀτ_k`` with ``v̇_k = (v_{k+1} − v_k)/h``;
    ``forward``: ``v_{k+1} − v_k − h FD(q_k, v_k, τ_k, λ_k)``, FD by the symbolic ABA.
    Both add ``q_{k+1} − q_k ⊕ h v_{k+1}``. ``h`` None: the step is the function's last input.
    """
    step = ca.SX.sym("h") if h is None else None
    h = step if h is None else h
    q, q1 = ca.SX.sym("q", sym.nq), ca.SX.sym("q1", sym.nq)
    v, v1 = ca.SX.sym("v", sym.nv), ca.SX.sym("v1", sym.nv)
    tau, lam = ca.SX.sym("tau", sym.robot.nj), ca.SX.sym("lam", 3 * len(contacts))
    J_s = sym.contact_jacobian(q, contacts, sym.placements(q))
    if kind == "inverse":
        dyn = sym.rnea(q, v, (v1 - v) / h) - J_s.T @ lam - selection_T(sym, tau)
    elif kind == "forward":
        dyn = v1 - v - h * sym.aba(q, v, selection_T(sym, tau) + J_s.T @ lam)
    else:
        raise InvalidConfig(f"dynamics must be one of {DYNAMICS}, got {kind!r}")
    manifold = q1 - sym.integrate(q, h * v1)
    inputs = [q, v, q1, v1, tau, lam] + ([step] if step is not None else [])
    return ca.Function(f"{kind}_defect", inputs, [ca.vertcat(dyn, manifold)])


def constrain_dynamics(c: Context, stance: tuple[str, ...], ks: list[int], lam: ca.MX) -> None:
    """Defects of the intervals ``ks`` (one stance) equal to zero."""
    ks_next = [k + 1 for k in ks]
    fun = c.functions.get(f"{c.dynamics}_defect", {"stance": stance},
                          lambda: dynamics_defect(c.sym, stance, None, c.dynamics), constants=1)  # fmt: skip
    args = (c.Q[:, ks], c.V[:, ks], c.Q[:, ks_next], c.V[:, ks_next], c.T[:, ks], lam)
    costate = (0 if c.dynamics == "forward" else c.sym.nv, c.sym.nv + c.sym.nq)
    c.b.constrain_mapped(f"dynamics {'+'.join(stance) or 'fixed'}", fun, args, 0.0, 0.0, knots=ks,
                         costate_rows=costate, constants=[c.task.step])  # fmt: skip
