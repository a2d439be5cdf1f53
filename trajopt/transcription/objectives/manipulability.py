"""``manipulability`` (thesis g_C): maximise ``Σ_k w′(q_k)``, Chiacchio's torque-scaled manipulability."""

from __future__ import annotations

import casadi as ca
import numpy as np

from trajopt.metrics.manipulability import (
    SPD_FLOOR,
    cholesky_root_det3,
    scaled_jacobian,
    scaled_manipulability,
)
from trajopt.transcription.objectives.base import Objective


class Manipulability(Objective):
    """Maximise ``Σ_k w′(q_k)/((M−1) w′(q_nominal))``; ``w′ = √det(J′J′ᵀ)`` by a 3 × 3 Cholesky factor.

    ``J′ = J_e,j diag(1/τ_max)`` (the EE's linear Jacobian on the actuated joints). The nominal
    value only scales the cost to order 1 (``w′`` itself is about 1e-7 m³/(N·m)³ on panda).
    """

    name = "manipulability"
    chain = ("feasible", "torque")
    summary = "maximise the torque-scaled manipulability √det(J′J′ᵀ) at every knot, the thesis' g_C"

    def cost(self, c):
        """``−Σ_k w′(q_k)/((M−1) w′_nominal)``."""
        robot, M = c.robot, c.task.knots
        q = ca.SX.sym("q", c.sym.nq)
        W = ca.diag(ca.DM(1.0 / robot.tau_max))
        J = c.sym.frame_jacobian(q, robot.spec.ee_frame)[:, robot.n_base :] @ W
        J_nominal = scaled_jacobian(robot, robot.q_nominal)
        floor = SPD_FLOOR * float(np.trace(J_nominal @ J_nominal.T))
        w = ca.Function("w", [q], [cholesky_root_det3(J @ J.T + floor * ca.DM.eye(3))])
        scale = scaled_manipulability(robot, robot.q_nominal)
        return -ca.sum2(w.map(M - 1)(c.Q[:, : M - 1])) / ((M - 1) * scale), {}


OBJECTIVE = Manipulability()
