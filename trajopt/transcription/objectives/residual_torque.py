"""``residual-torque`` (thesis g_B): maximise ``Σ_k (τ_max − τ_k)ᵀ(τ_max − τ_k)`` (DESIGN §4.1)."""

from __future__ import annotations

import casadi as ca
import numpy as np

from trajopt.transcription.objectives.base import Objective


class ResidualTorque(Objective):
    """Maximise ``Σ_k (τ_max − τ_k)ᵀ(τ_max − τ_k)/(M−1)``, scaled by ``Σ τ_max²`` (as eq. 18 of the thesis).

    It rewards torque far from the *upper* limit: its maximum is at ``τ = −τ_max``, so it drives
    the torques towards their lower limits, not to the middle of the range (DESIGN §4.1).
    """

    name = "residual-torque"
    chain = ("feasible", "torque")
    summary = "maximise Σ (τ_max − τ)ᵀ(τ_max − τ), the thesis' g_B (rewards torques far from +τ_max)"

    def cost(self, c):
        """``−Σ_k ‖τ_max − τ_k‖²/((M−1) Σ τ_max²)``."""
        hi = ca.DM(c.robot.tau_max)
        residual = ca.repmat(hi, 1, c.task.knots - 1) - c.T
        return -ca.sumsqr(residual) / ((c.task.knots - 1) * float(np.sum(c.robot.tau_max**2))), {}


OBJECTIVE = ResidualTorque()
