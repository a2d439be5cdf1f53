"""``force-polytope`` (thesis g_D): maximise the ball radius of the static force polytope ``P(q_k)``.

The SUF machinery with zero torque offsets: ``P(q) = {f : |J_e,jᵀ f| ≤ τ_max}``, the forces
the joints could resist if the motion needed no torque (DESIGN §4.1). Fixed base only: a
floating base has no static force polytope without its contact forces.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from surrogate.errors import InvalidTask
from trajopt.suf.affine import fixed_base_closed_form
from trajopt.transcription.constraints.suf import suf_constraints
from trajopt.transcription.objectives.base import TORQUE_REGULARISER, Objective, torque_cost


class ForcePolytope(Objective):
    """Maximise ``Σ_k B_r(P(q_k))/(M−1)`` (§3.1 with ``τ = 0``), plus the torque regulariser."""

    name = "force-polytope"
    chain = ("feasible", "torque")
    summary = "maximise the ball radius of the static force polytope P(q) (τ = 0 offsets), the thesis' g_D"

    def declare(self, c):
        """``rho`` (1 × M−1); refuses a floating base."""
        if c.robot.spec.floating_base:
            raise InvalidTask(
                f"force-polytope is defined for fixed-base robots; {c.robot.name} has a floating base"
            )
        c.extra["rho"] = c.b.variable("rho", 1, c.task.knots - 1)

    def constrain_interval(self, c, stance, ks, lam, normals):
        """``‖ρ J_e,j[i]‖² ≤ τ_max,i²`` at the knots ``ks`` (the squared rows of §3.1, ``τ = 0``)."""
        suf = suf_constraints(c.sym, stance, normals, c.mu, c.robot.spec.ee_frame)
        zeros = ca.DM.zeros(c.robot.nj, len(ks))
        empty = ca.DM.zeros(0, len(ks))
        out = suf.map(len(ks))(c.Q[:, ks], zeros, empty, c.extra["rho"][:, ks], empty)
        c.b.constrain("force polytope", out, -np.inf, 0.0, knots=ks)

    def cost(self, c):
        """``−Σ ρ_k/(M−1)`` plus the regulariser."""
        return -ca.sum2(c.extra["rho"]) / (c.task.knots - 1) + TORQUE_REGULARISER * torque_cost(c), {}

    def set_bounds(self, p):
        """``ρ ≥ 0``."""
        p.pack(p.lbx, "rho", np.zeros((1, p.knots - 1)))

    def warm_start(self, problem, previous, x0):
        """The closed form ``min_i τ_max,i/‖J_e[:, i]‖`` at the previous plan's knots."""
        robot, Q = problem.robot, previous.blocks["q"]
        rho = [fixed_base_closed_form(robot, Q[:, k], np.zeros(robot.nj)) for k in range(problem.knots - 1)]
        x0 = x0.copy()
        problem.pack(x0, "rho", np.array(rho)[None, :])
        return x0


OBJECTIVE = ForcePolytope()
