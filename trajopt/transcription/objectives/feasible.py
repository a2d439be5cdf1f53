"""``feasible``: no cost, the first solve of every chain (``docs/DESIGN.md`` §4)."""

from __future__ import annotations

import casadi as ca

from trajopt.transcription.objectives.base import Objective


class Feasible(Objective):
    """Any trajectory that satisfies the constraints."""

    name = "feasible"
    summary = "no cost: any trajectory within the constraints"

    def cost(self, c):
        """Zero."""
        return ca.MX(0), {}


OBJECTIVE = Feasible()
