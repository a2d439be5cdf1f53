"""The objective of ``suf plan``: its flags, and the configured objective they make."""

from __future__ import annotations

import argparse

from surrogate.errors import InvalidTask
from training.cli.common import nonnegative_float
from trajopt.suf.vertex import DIRECTION_COUNTS
from trajopt.transcription.constraints.suf import CONE_FORMS, NORM_SMOOTHING
from trajopt.transcription.objectives import get_objective, objective_names
from trajopt.transcription.objectives.configured import SURROGATE_FORMS, ConfiguredObjective
from trajopt.transcription.objectives.suf_exact import DEFAULT_CONE_FORM, DEFAULT_MOTION_WEIGHT
from trajopt.transcription.objectives.suf_vertex import DEFAULT_DIRECTIONS


def load_planning_surrogate(robot, objective: str, checkpoint: str | None, kappa=None, trust_weight=None):
    """The checkpoint an objective needs (``InvalidTask`` without one), else None; planning overrides."""
    if not get_objective(objective).needs_checkpoint:
        return None
    if not checkpoint:
        raise InvalidTask(f"the {objective} objective needs --checkpoint PATH (see checkpoints/)")
    from trajopt.transcription.surrogate_binding import load_surrogate

    return load_surrogate(robot, checkpoint).with_planning(kappa=kappa, trust_weight=trust_weight)


OWN_OPTIONS = {"directions": ("suf-vertex",), "cone_form": ("suf-exact",),
               "motion_weight": ("suf-exact", "suf-surrogate")}  # fmt: skip
"""The objectives' own options of ``suf plan`` and the objectives that take each."""


def configured_objective(args: argparse.Namespace, robot) -> ConfiguredObjective:
    """``--objective`` with its own options and, for a learned cost, its checkpoint and form."""
    surrogate = load_planning_surrogate(robot, args.objective, args.checkpoint, args.kappa, args.trust_weight)
    own = {}
    for name, takers in OWN_OPTIONS.items():
        value = getattr(args, name)
        if value is None:
            continue
        if args.objective not in takers:
            flag = "--" + name.replace("_", "-")
            raise InvalidTask(f"{flag} is an option of {' and '.join(takers)}, not of {args.objective}")
        own[name] = value
    return ConfiguredObjective(args.objective, own, surrogate, args.surrogate_form or "reduced")


LEARNED_OPTIONS = ("checkpoint", "kappa", "trust_weight", "surrogate_form", "strict")
"""Options of the objectives with a learned cost only (a checkpoint)."""


def refuse_learned_options(args: argparse.Namespace) -> None:
    """Refuse an option of a learned cost given with an objective that has none (it would be ignored)."""
    if get_objective(args.objective).needs_checkpoint:
        return
    given = [name for name in LEARNED_OPTIONS if getattr(args, name) not in (None, False)]
    if given:
        flags = ", ".join("--" + name.replace("_", "-") for name in given)
        raise InvalidTask(f"{flags}: option(s) of the objectives with a learned cost (a checkpoint), "
                          f"not of {args.objective}")  # fmt: skip


def add_objective_arguments(p: argparse.ArgumentParser) -> None:
    """``--objective`` and the options of the objectives (their own, and those of a learned cost)."""
    p.add_argument(
        "--objective",
        default="torque",
        choices=objective_names(),
        help="what the last solve of the chain optimises (DESIGN §4)",
    )
    p.add_argument(
        "--checkpoint", help="objectives with a surrogate: checkpoint folder (e.g. checkpoints/anymal_kinova)"
    )
    p.add_argument("--surrogate-form", choices=SURROGATE_FORMS,
                   help="how a learned cost enters the NLP: reduced (default), or lifted layers")  # fmt: skip
    p.add_argument(
        "--kappa", type=nonnegative_float, help="learned cost: weight of the ensemble's spread (default: the "
        "checkpoint's)"
    )  # fmt: skip
    p.add_argument(
        "--trust-weight", type=nonnegative_float, help="learned cost: β of the trust-region penalty [N] "
        "(default: the checkpoint's)"
    )  # fmt: skip
    p.add_argument(
        "--directions", type=int, choices=tuple(DIRECTION_COUNTS), help="suf-vertex: vertices of the "
        f"geodesic polytope (default {DEFAULT_DIRECTIONS}; R/r 1.258, 1.070, 1.018, 1.005)"
    )  # fmt: skip
    p.add_argument(
        "--cone-form", choices=CONE_FORMS, help="suf-exact: the §3.1 cones as ‖x‖² ≤ t² (squared) or "
        f"√(‖x‖² + ε²) ≤ t (norm, ε = {NORM_SMOOTHING:g}) (default: {DEFAULT_CONE_FORM}; DESIGN §4.2)"
    )  # fmt: skip
    p.add_argument(
        "--motion-weight", type=nonnegative_float, help="suf-exact, suf-surrogate: weight of Σ‖v_k‖²/(M−1) "
        f"in the cost (default: {DEFAULT_MOTION_WEIGHT:g} for suf-exact, 0 for suf-surrogate; DESIGN §4.2)"
    )  # fmt: skip
    p.add_argument(
        "--strict", action="store_true", help="exit 3 when a learned plan's exact SUF mean is below its warm "
        "start's (torque)"
    )  # fmt: skip
