"""``suf plan``: optimise a task, judge the trajectory exactly, write its files."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from surrogate.errors import InvalidTask, PlanFailed
from training.cli.common import (
    KNOTS_MAX,
    ROBOT_HELP,
    add_format_option,
    finite_float,
    ipopt_print_level,
    knot_count,
    nonnegative_float,
    positive_float,
    positive_int,
)
from trajopt.defaults import DEFAULTS
from trajopt.measures import get_target
from trajopt.model.robots import load_robot
from trajopt.reports.tables import markdown_table
from trajopt.suf.validity import VIOLATION_RTOL, VIOLATION_TOL
from trajopt.suf.vertex import DIRECTION_COUNTS
from trajopt.transcription.constraints.dynamics import DYNAMICS
from trajopt.transcription.constraints.suf import CONE_FORMS, NORM_SMOOTHING
from trajopt.transcription.objectives import get_objective, objective_names
from trajopt.transcription.objectives.suf_exact import DEFAULT_CONE_FORM, DEFAULT_MOTION_WEIGHT
from trajopt.transcription.objectives.suf_vertex import DEFAULT_DIRECTIONS
from trajopt.transcription.problem import SURROGATE_FORMS
from trajopt.transcription.refine import REFINE_STARTS
from trajopt.transcription.tasks import TASKS, get_task


def _load_surrogate(robot, objective: str, checkpoint: str | None, kappa=None, trust_weight=None):
    """The checkpoint an objective needs (``InvalidTask`` without one), else None; planning overrides."""
    from surrogate.errors import InvalidTask

    if not get_objective(objective).needs_checkpoint:
        return None
    if not checkpoint:
        raise InvalidTask(f"the {objective} objective needs --checkpoint PATH (see checkpoints/)")
    from trajopt.transcription.objectives.suf_surrogate import load_surrogate

    return load_surrogate(robot, checkpoint).with_planning(kappa=kappa, trust_weight=trust_weight)


def below_warm_start(chain, chain_suf, metric: str = "exact SUF mean") -> str | None:
    """The one-line warning when a learned plan's exact metric mean is below its warm start's (torque)."""
    if not get_objective(chain[-1].objective).needs_checkpoint:
        return None
    torque = [m for r, m in zip(chain, chain_suf) if r.objective == "torque"]
    if not torque or not chain_suf[-1] < torque[0]:
        return None
    return (
        f"WARNING: the {chain[-1].objective} plan's {metric} {chain_suf[-1]:.2f} N is below its warm "
        f"start's (torque, {torque[0]:.2f} N): the surrogate was fooled; do not use this plan"
    )


def _check_rows(j) -> list[tuple]:
    v, stats, stars = j.validation, j.affine_stats, j.rho_star[:, 0]

    def failed(results, what: str) -> list[tuple]:  # a knot left out of min / mean / max is said so
        bad = [(k, r) for k, r in enumerate(results) if not r.ok]
        if not bad:
            return []
        k, r = bad[0]
        why = f"{r.status}: {r.violations[0]}" if r.violations else r.status
        text = f"{len(bad)} of {len(results)}; first: knot {k}, {why}"
        return [(f"knots without {what} (not in the min / mean / max)", text.replace("|", "\\|"))]

    rows = [
        ("max dynamics defect (Pinocchio RNEA) [N, N·m]", v.dynamics_defect),
        ("max configuration defect", v.configuration_defect),
        ("one-step re-simulation gap (Pinocchio ABA) [m/s]", v.resimulation_gap),
        ("max pyramid row a·λ [N]", v.pyramid_violation),
        ("max stance-foot drift [m]", v.foot_drift),
        ("max EE task error [m]", v.ee_error),
        (f"limit violations (q, v, τ), tolerance max({VIOLATION_TOL:g}, {VIOLATION_RTOL:g}·|limit|)",
         ", ".join(f"{x:.2g}" for x in v.limit_violation.values())),
        ("exact SUF min / mean / max [N]", f"{stats['min']:.2f} / {stats['mean']:.2f} / {stats['max']:.2f}"),
        *failed(j.affine_results, "an exact SUF"),
        ("true SUF ρ* min / mean / max [N] (certified lower bound)",
         " / ".join(f"{f(stars):.2f}" for f in (np.nanmin, np.nanmean, np.nanmax))),
        *failed(j.rho_star_results, "a certified ρ*"),
    ]  # fmt: skip
    if j.prediction is not None:
        err = j.prediction_error
        rows.append(("surrogate prediction mean [N] (not the SUF)", f"{np.nanmean(j.prediction):.2f}"))
        rows.append((f"surrogate ({j.target} SUF) error ρ̂ − exact mean / max |·| [N]",
                     f"{np.nanmean(err):+.2f} / {np.nanmax(np.abs(err)):.2f}"))  # fmt: skip
    return rows


def refine_levels(text: str) -> tuple[int, ...]:
    """``K1,K2,...`` → increasing knot counts (argparse type)."""
    try:
        levels = tuple(int(k) for k in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"--refine takes knot counts like 11,21,41, got {text!r}") from None
    if len(levels) < 2 or levels[0] < 3 or any(b <= a for a, b in zip(levels, levels[1:])):
        raise argparse.ArgumentTypeError(
            f"--refine needs at least two increasing knot counts >= 3, got {text!r}"
        )
    if levels[-1] > KNOTS_MAX:
        raise argparse.ArgumentTypeError(f"at most {KNOTS_MAX} knots, got {levels[-1]}")
    return levels


def _refined_chain(robot, task, args, options, surrogate, own):
    """The coarse-to-fine chain as one list: the coarse chain, then each finer level's solves."""
    from trajopt.transcription.refine import plan_refined

    if args.knots is not None and args.knots != args.refine[-1]:
        raise InvalidTask(f"--knots {args.knots} differs from the finest --refine level {args.refine[-1]}")
    if args.surrogate_form not in (None, "reduced"):
        raise InvalidTask("--refine plans with the reduced surrogate form only")
    refined = plan_refined(robot, task, args.objective, args.refine, options, surrogate, args.dynamics, own,
                           args.refine_start)  # fmt: skip
    return refined.steps


def _write_plan(args, chain, judgement, chain_suf, learned) -> dict[str, Path]:
    """Write the plan's files into a staging folder that replaces ``--out`` whole once complete."""
    from surrogate.files import staged_folder
    from trajopt.reports.plan_files import is_plan_folder, write_outputs

    out = Path(args.out)
    with staged_folder(out, "plan", is_plan_folder, overwrite=args.overwrite) as staging:
        written = write_outputs(chain, judgement, staging, chain_suf, html=not args.no_html,
                                meshes=args.meshes, learned=learned, fmt=args.format)  # fmt: skip
    return {name: out / path.name for name, path in written.items()}


LEARNED_OPTIONS = ("checkpoint", "kappa", "trust_weight", "surrogate_form", "strict")
"""Options of the objectives with a learned cost only (a checkpoint)."""


def _refuse_learned_options(args: argparse.Namespace) -> None:
    """Refuse an option of a learned cost given with an objective that has none (it would be ignored)."""
    if get_objective(args.objective).needs_checkpoint:
        return
    given = [name for name in LEARNED_OPTIONS if getattr(args, name) not in (None, False)]
    if given:
        flags = ", ".join("--" + name.replace("_", "-") for name in given)
        raise InvalidTask(f"{flags}: option(s) of the objectives with a learned cost (a checkpoint), "
                          f"not of {args.objective}")  # fmt: skip


def cmd_plan(args: argparse.Namespace) -> int:
    """Plan a task, judge it (Pinocchio, exact SUF, ρ*), write trajectory, summary, plot and 3-D view."""
    from surrogate.files import check_replaceable, refuse_inside_output
    from trajopt.reports.plan_files import is_plan_folder
    from trajopt.transcription.judge import judge_result
    from trajopt.transcription.solve import SolveOptions, plan

    refuse_inside_output(args.out)
    check_replaceable(Path(args.out), "plan", is_plan_folder, args.overwrite)  # before any work
    _refuse_learned_options(args)
    task = get_task(args.task)
    if args.slope is not None:
        task = task.with_options(slope_deg=args.slope)
    if args.duration is not None:
        task = task.with_options(duration=args.duration)
    robot = load_robot(args.robot or task.robot)
    options = SolveOptions(max_iter=args.max_iter, print_level=args.ipopt_print_level)
    surrogate = _load_surrogate(robot, args.objective, args.checkpoint, args.kappa, args.trust_weight)
    own = {}
    if args.directions is not None:
        if args.objective != "suf-vertex":
            raise InvalidTask(f"--directions is an option of suf-vertex, not of {args.objective}")
        own["directions"] = args.directions
    if args.cone_form is not None:
        if args.objective != "suf-exact":
            raise InvalidTask(f"--cone-form is an option of suf-exact, not of {args.objective}")
        own["cone_form"] = args.cone_form
    if args.motion_weight is not None:
        if args.objective not in ("suf-exact", "suf-surrogate"):
            raise InvalidTask(
                f"--motion-weight is an option of suf-exact and suf-surrogate, not of {args.objective}"
            )
        own["motion_weight"] = args.motion_weight
    try:
        if args.refine:
            chain = _refined_chain(robot, task, args, options, surrogate, own)
        else:
            chain = plan(robot, task, args.objective, args.knots, args.dynamics, options, surrogate,
                         args.surrogate_form or "reduced", own)  # fmt: skip
    except PlanFailed as exc:  # exit 3: the solver ran and failed, unlike a bad input (2)
        print(f"error: {exc}", file=sys.stderr)
        return 3
    result = chain[-1]
    chain_suf = [judge_result(r, rho_star=False).affine_stats["mean"] for r in chain[:-1]]
    judgement = judge_result(result, surrogate)
    chain_suf.append(judgement.affine_stats["mean"])
    learned = None  # a surrogate of another metric than the affine SUF is judged by that metric
    measure = get_target(surrogate.target) if surrogate is not None else None
    metric = measure.report_name if measure is not None and not measure.primary else None
    if metric is not None:
        stars = measure.of_rho_star  # ρ* of every solve only where it is the learned metric
        learned = [float(np.nanmean(judge_result(r, surrogate, rho_star=stars).label)) for r in chain[:-1]]
        learned.append(float(np.nanmean(judgement.label)))
    paths = _write_plan(args, chain, judgement, chain_suf, learned)
    print(
        f"{robot.name} · {task.name} · {args.objective} · {result.problem.knots} knots "
        f"({args.dynamics} dynamics)\n"
    )
    rows = [(r.objective, r.problem.knots, r.status, r.iterations, r.wall_time, r.setup_time, m)
            for r, m in zip(chain, chain_suf)]  # fmt: skip
    header = ("solve", "knots", "status", "iterations", "IPOPT time [s]", "set-up [s]", "exact SUF mean [N]")
    print(markdown_table(header,
                         rows))  # fmt: skip
    torque = [m for r, m in zip(chain, chain_suf) if r.objective == "torque"]
    if args.objective.startswith("suf-") and torque:
        gain = chain_suf[-1] - torque[0]
        print(f"\n{args.objective} vs torque, exact SUF mean along the trajectory: {chain_suf[-1]:.2f} N vs "
              f"{torque[0]:.2f} N ({gain:+.2f} N, {100 * gain / torque[0]:+.1f} %)")  # fmt: skip
    print("\n" + markdown_table(("check", "value"), _check_rows(judgement)))
    print("\nwritten: " + ", ".join(str(p) for p in paths.values()))
    if learned is not None:
        start = next(v for r, v in zip(chain, learned) if r.objective == "torque")
        print(f"\n{args.objective} vs torque, {metric} along the trajectory: "
              f"{learned[-1]:.2f} N vs {start:.2f} N")  # fmt: skip
    warning = (below_warm_start(chain, learned, metric) if learned is not None
               else below_warm_start(chain, chain_suf))  # fmt: skip
    if warning:
        print(f"\n{warning}")
        print(warning, file=sys.stderr)
        return 3 if args.strict else 0
    return 0


def register(sub, bench_sub) -> None:
    """Add ``suf plan``."""
    p = sub.add_parser("plan", help="optimise a task's trajectory and judge it (docs/DESIGN.md §4–5)")
    p.add_argument("--robot", help=ROBOT_HELP + " (default: the task's robot)")
    p.add_argument("--task", default="pick-place", help=", ".join(TASKS))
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
    p.add_argument("--knots", type=knot_count, help="number of knots M (default: the task's)")
    p.add_argument(
        "--refine",
        type=refine_levels,
        metavar="K1,K2,...",
        help="coarse-to-fine: the chain on K1 knots, then the objective on each finer mesh "
        "from the previous level, interpolated (DESIGN §4.2)",
    )
    p.add_argument("--refine-start", choices=REFINE_STARTS, default="duals",
                   help="how each finer --refine level starts: 'duals' (default) the previous solution and "
                   "its multipliers, interpolated; 'restore' a feasibility solve first, primal only; "
                   "'primal' the interpolated solution alone")  # fmt: skip
    p.add_argument("--duration", type=positive_float, help="motion duration [s] (default: the task's)")
    p.add_argument("--slope", type=finite_float, help="ground slope [deg] (pick-place-ramp)")
    p.add_argument(
        "--dynamics", default="inverse", choices=DYNAMICS, help="dynamics defects of the transcription"
    )
    p.add_argument(
        "--max-iter",
        type=positive_int,
        default=DEFAULTS.plan_max_iter,
        help="IPOPT iteration limit per solve",
    )
    p.add_argument(
        "--ipopt-print-level", type=ipopt_print_level, default=0, help="IPOPT's own output, 0 (silent) to 12"
    )
    p.add_argument("--no-html", action="store_true", help="skip the 3-D HTML animation")
    p.add_argument("--meshes", action="store_true", help="embed the visual meshes in the HTML (~100 MB)")
    add_format_option(p)
    p.add_argument("--out", default="out/plan", help="output folder (written whole when the plan is done)")
    p.add_argument("--overwrite", action="store_true", help="replace a plan already in --out, whole")
    p.set_defaults(func=cmd_plan, outputs={"out": "folder"})
