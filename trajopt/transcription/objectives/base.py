"""The contract of an objective: how it adds itself to the NLP and how it is warm-started."""

from __future__ import annotations

from typing import ClassVar

import casadi as ca
import numpy as np

from surrogate.errors import InvalidTask
from trajopt.transcription.builder import Context

TORQUE_REGULARISER = 1e-3
"""Weight of the torque cost inside the SUF objectives (``docs/DESIGN.md`` §6): the max-SUF
optimum is not unique once ρ reaches a cap no motion can move, and this picks the
least-effort one (the weights tried: ``bench/NOTES.md`` §levers)."""


def motion_weight_of(options: dict, default: float) -> float:
    """The ``motion_weight`` option (≥ 0), ``default`` when it is not given."""
    w = options.get("motion_weight", default)
    if not (isinstance(w, (int, float)) and np.isfinite(w) and w >= 0):
        raise InvalidTask(f"motion weight must be a finite number >= 0, got {w!r}")
    return float(w)


def motion_cost(c: Context) -> ca.MX:
    """``Σ_k ‖v_k‖²/(M−1)`` over every knot: how much the robot moves (DESIGN §4.2)."""
    return ca.sumsqr(c.V) / (c.task.knots - 1)


def torque_cost(c: Context) -> ca.MX:
    """``Σ (τ_kᵀτ_k + λ_kᵀλ_k)/(M−1)``, the baseline of §4."""
    return (ca.sumsqr(c.T) + ca.sumsqr(c.L)) / (c.task.knots - 1)


class Objective:
    """One objective of ``suf plan --objective``; subclasses override the hooks they need.

    ``chain`` names the objectives solved before it, each warm-starting the next
    (§4). ``needs_checkpoint``: the objective plans with a trained surrogate.
    """

    name: ClassVar[str]
    chain: ClassVar[tuple[str, ...]] = ()
    needs_checkpoint: ClassVar[bool] = False
    summary: ClassVar[str] = ""
    option_names: ClassVar[tuple[str, ...]] = ()
    """Keys this objective reads from the problem's ``options`` (for example ``directions``)."""

    def declare(self, c: Context) -> None:
        """Add variables placed right after ``Q, V, T, L`` (none by default)."""

    def constrain_interval(self, c: Context, stance: tuple[str, ...], ks: list[int], lam: ca.MX,
                           normals: np.ndarray) -> None:  # fmt: skip
        """Add constraints on the intervals ``ks`` of one stance (none by default)."""

    def cost(self, c: Context) -> tuple[ca.MX, dict]:
        """The cost to minimise and what the warm start needs later (stored in ``problem.info``)."""
        raise NotImplementedError

    def set_bounds(self, problem) -> None:
        """Bounds of the objective's own variables (none by default)."""

    def warm_start(self, problem, previous, x0: np.ndarray) -> np.ndarray:
        """``x0`` completed for this objective's own variables from a previous solve."""
        return x0

    def solver_setup(self, problem) -> tuple[dict, dict] | None:
        """The NLP dict and ``nlpsol`` options, when the objective supplies its own derivatives."""
        return None

    def knot_cost(self, problem) -> tuple[ca.MX, object]:
        """The cost as an expression that expands to SX, and a term with its own derivatives (or None).

        Used when the NLP is assembled from knot functions (:mod:`trajopt.transcription.nlp`).
        """
        return problem.f, None

    def complete(self, problem, x0: np.ndarray) -> np.ndarray:
        """Set variables that follow from the others at ``x0`` (for example lifted layers)."""
        return x0
