"""``torque``: the baseline, least squared torques and forces (``docs/DESIGN.md`` §4)."""

from __future__ import annotations

from trajopt.transcription.objectives.base import Objective, torque_cost


class Torque(Objective):
    """Minimise ``Σ (τᵀτ + λᵀλ)/(M−1)``."""

    name = "torque"
    chain = ("feasible",)
    summary = "least squared torques and contact forces (the baseline)"

    def cost(self, c):
        """The torque cost."""
        return torque_cost(c), {}


OBJECTIVE = Torque()
