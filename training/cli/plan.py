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
    positive_float,
    positive_int,
)
from training.cli.plan_objective import add_objective_arguments, configured_objective, refuse_learned_options
from trajopt.defaults import DEFAULTS
from trajopt.measures import get_target
from trajopt.model.robots import load_robot
from trajopt.reports.tables import markdown_table
from trajopt.suf.validity import VIOLATION_RTOL, VIOLATION_TOL
from trajopt.transcription.chain import REFINE_STARTS
from trajopt.transcription.constraints.dynamics import DYNAMICS
from trajopt.transcription.objectives import get_objective
from trajopt.transcription.objectives.configured import ConfiguredObjective
from trajopt.transcription.tasks import TASKS, get_task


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

    contacts = any(s.contacts for s in j.states)
    rows = [
        ("max dynamics defect (Pinocchio RNEA) [N, N·m]", v.dynamics_defect),
        ("max configuration defect", v.configuration_defect),
        ("one-step re-simulation gap (Pinocchio ABA) [m/s]", v.resimulation_gap),
        ("max pyramid row a·λ [N]", v.pyramid_violation if contacts else "- (no contacts)"),
        ("max stance-foot drift [m]", v.foot_drift if contacts else "- (no contacts)"),
        ("max EE task error [m]", v.ee_error),
        (f"largest limit overshoot (q, v, τ); a violation only above max({VIOLATION_TOL:g}, "
         f"{VIOLATION_RTOL:g}·abs(limit))", ", ".join(f"{x:.3g}" for x in v.limit_violation.values())),
        ("exact SUF min / mean / max [N]", f"{stats['min']:.2f} / {stats['mean']:.2f} / {stats['max']:.2f}"),
        *failed(j.affine_results, "an exact SUF"),
        ("true SUF ρ* min / mean / max [N] (certified lower bound)",
         " / ".join(f"{f(stars):.2f}" for f in (np.nanmin, np.nanmean, np.nanmax))),
        *failed(j.rho_star_results, "a certified ρ*"),
    ]  # fmt: skip
    if j.prediction is not None:
        err = j.prediction_error
        rows.append(("surrogate prediction mean [N] (not the SUF)", f"{np.nanmean(j.prediction):.2f}"))
        rows.append((f"surrogate ({j.target} SUF) error ρ̂ − exact mean / max abs [N]",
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


def _chain(robot, task, args, objective: ConfiguredObjective, options) -> list:
    """Every solve of the plan (``--refine``: coarse to fine), in order."""
    from trajopt.transcription.chain import plan

    mesh = args.knots
    if args.refine:
        if args.knots is not None and args.knots != args.refine[-1]:
            raise InvalidTask(f"--knots {args.knots} differs from the finest --refine level "
                              f"{args.refine[-1]}")  # fmt: skip
        mesh = args.refine
    return plan(robot, task, objective, mesh=mesh, refine_start=args.refine_start, dynamics=args.dynamics,
                options=options).steps  # fmt: skip


def _write_plan(args, chain, judgement, chain_suf, learned) -> dict[str, Path]:
    """Write the plan's files into a staging folder that replaces ``--out`` whole once complete."""
    from surrogate.files import staged_folder
    from trajopt.reports.plan_files import is_plan_folder, write_outputs

    out = Path(args.out)
    with staged_folder(out, "plan", is_plan_folder, overwrite=args.overwrite) as staging:
        written = write_outputs(chain, judgement, staging, chain_suf, html=not args.no_html,
                                meshes=args.meshes, learned=learned, fmt=args.format)  # fmt: skip
    return {name: out / path.name for name, path in written.items()}


def cmd_plan(args: argparse.Namespace) -> int:
    """Plan a task, judge it (Pinocchio, exact SUF, ρ*), write trajectory, summary, plot and 3-D view."""
    from surrogate.files import check_replaceable, refuse_inside_output
    from trajopt.reports.plan_files import is_plan_folder
    from trajopt.transcription.solve import SolveOptions

    refuse_inside_output(args.out)
    check_replaceable(Path(args.out), "plan", is_plan_folder, args.overwrite)  # before any work
    refuse_learned_options(args)
    task = get_task(args.task)
    if args.slope is not None:
        task = task.with_options(slope_deg=args.slope)
    if args.duration is not None:
        task = task.with_options(duration=args.duration)
    robot = load_robot(args.robot or task.robot)
    objective = configured_objective(args, robot)
    options = SolveOptions(max_iter=args.max_iter, print_level=args.ipopt_print_level)
    try:
        chain = _chain(robot, task, args, objective, options)
    except PlanFailed as exc:  # exit 3: the solver ran and failed, unlike a bad input (2)
        print(f"error: {exc}", file=sys.stderr)
        return 3
    return _report(args, robot, task, chain, objective.surrogate)


def _judged(chain, surrogate):
    """The final solve's judgement, every solve's exact SUF mean, and the learned metric's.

    The learned metric: for a surrogate of another metric than the affine SUF, every solve's
    mean of that metric (else None), with the metric's name.
    """
    from trajopt.transcription.judge import judge_result

    chain_suf = [judge_result(r, rho_star=False).affine_stats["mean"] for r in chain[:-1]]
    judgement = judge_result(chain[-1], surrogate)
    chain_suf.append(judgement.affine_stats["mean"])
    learned = None  # a surrogate of another metric than the affine SUF is judged by that metric
    measure = get_target(surrogate.target) if surrogate is not None else None
    metric = measure.report_name if measure is not None and not measure.primary else None
    if metric is not None:
        stars = measure.of_rho_star  # ρ* of every solve only where it is the learned metric
        learned = [float(np.nanmean(judge_result(r, surrogate, rho_star=stars).label)) for r in chain[:-1]]
        learned.append(float(np.nanmean(judgement.label)))
    return judgement, chain_suf, learned, metric


def _report(args, robot, task, chain, surrogate) -> int:
    """Judge the plan, write its files, print its tables; the exit code (3: a fooled surrogate, --strict)."""
    judgement, chain_suf, learned, metric = _judged(chain, surrogate)
    paths = _write_plan(args, chain, judgement, chain_suf, learned)
    print(
        f"{robot.name} · {task.name} · {args.objective} · {chain[-1].problem.knots} knots "
        f"({args.dynamics} dynamics)\n"
    )
    rows = [(r.objective, r.problem.knots, r.status, r.iterations, r.wall_time, r.setup_time, f"{m:.2f}")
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
    add_objective_arguments(p)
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
