"""The chapter-3 metrics of a state (thesis g_A, g_C, g_D, g_F; DESIGN §4.1), fixed base only but g_A.

g_A's torque expenditure ``‖τ‖²``, g_C's torque-scaled manipulability ``w′(q)``, g_D's ball
radius of the static force polytope ``P(q)`` and g_F's cone volume ``vol(P′ ∩ C)``, reported
as its cube root [N] (the value a ``cone`` surrogate learns). g_E is the affine SUF.
"""

from __future__ import annotations

import numpy as np

from surrogate.card import TARGETS
from surrogate.features import TARGET_FEATURE_VERSIONS
from trajopt.measures.measure import Measure, register
from trajopt.measures.suf import NAN  # the SUF measures register first
from trajopt.metrics.cone_volume import ForceCone, cone_volume
from trajopt.metrics.manipulability import scaled_manipulability
from trajopt.suf.affine import fixed_base_closed_form


def _each(one):
    """The batch form of a per-state function: ``one`` of each state."""
    return lambda robot, states, **options: [one(robot, s, **options) for s in states]


def _cone_one(robot, state, cone: ForceCone | None = None):
    return cone_volume(robot, state, cone)


def _cone_of_training(training: dict) -> dict:
    stored = training["cone"]
    return {"cone": ForceCone(tuple(stored["axis"]), stored["half_angle_deg"], stored["faces"])}


CONE = register(Measure(
    "cone", TARGETS["cone"], "N",
    _cone_one, _each(_cone_one), lambda r: np.cbrt(r.volume) if r.ok else NAN,
    report_name="exact ∛cone volume mean", columns=("cone_volume", "cone_root", "cone_status"),
    value_column="cone_root", status_column="cone_status", kept=("solved",), judge_field="cone_results",
    feature_version=TARGET_FEATURE_VERSIONS["cone"], datagen_label="cone", options=("cone",),
    options_of_training=_cone_of_training, fixed_base_only=True, needs_cone=True, exact_reference=False,
))  # fmt: skip


def _torque_one(robot, state) -> float:
    tau = np.asarray(state.tau, float)
    return float(tau @ tau)


TORQUE = register(Measure(
    "torque-expenditure", "the torque expenditure ‖τ‖² of the thesis' g_A", "N²·m²", _torque_one,
    _each(_torque_one), float, report_name="torque expenditure mean",
))  # fmt: skip


def _manipulability_one(robot, state) -> float:
    return scaled_manipulability(robot, state.q)


MANIPULABILITY = register(Measure(
    "manipulability", "Chiacchio's torque-scaled manipulability w′(q) of the thesis' g_C", "N⁻³",
    _manipulability_one, _each(_manipulability_one), float, report_name="manipulability mean",
    fixed_base_only=True,
))  # fmt: skip


def _polytope_one(robot, state) -> float:
    return fixed_base_closed_form(robot, state.q, np.zeros(robot.nj))


FORCE_POLYTOPE = register(Measure(
    "force-polytope", "the ball radius of the static force polytope P(q) (τ = 0), the thesis' g_D", "N",
    _polytope_one, _each(_polytope_one), float, report_name="force-polytope radius mean",
    fixed_base_only=True,
))  # fmt: skip
