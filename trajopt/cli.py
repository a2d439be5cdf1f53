"""The trajopt layer's commands: ``suf robots``, ``suf suf``, ``suf plan``, ``suf bench suf|trajopt``.

The ``suf`` program itself is assembled in :mod:`training.cli`, the top of the dependency
chain (trajopt ← datagen ← training); each layer registers its own sub-commands.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from trajopt.report import markdown_table
from trajopt.robots import DEFAULT_ROBOT, REGISTERED, load_robot

ROBOT_HELP = f"registered name ({', '.join(REGISTERED)}) or path to a robot spec .toml"


def cmd_robots(args: argparse.Namespace) -> int:
    """List robots with DoF, contacts, EE, mass and torque limits."""
    names = args.robot or list(REGISTERED)
    rows = []
    for name in names:
        robot = load_robot(name)
        limits = robot.tau_max
        rows.append(
            (
                robot.name,
                "floating" if robot.spec.floating_base else "fixed",
                robot.nj,
                " ".join(robot.spec.contact_frames) or "-",
                robot.spec.ee_frame,
                robot.total_mass,
                f"{limits.min():g}–{limits.max():g}",
                robot.spec.friction,
            )
        )
    header = (
        "robot",
        "base",
        "actuated DoF",
        "contacts",
        "EE frame",
        "mass [kg]",
        "torque limits [N·m]",
        "mu",
    )
    print(markdown_table(header, rows))
    return 0


def _state_from_args(robot, args):
    from trajopt.equilibrium import static_equilibrium
    from trajopt.friction import slope_normal
    from trajopt.state import load_state_json, make_state

    raw = load_state_json(robot, args.state) if args.state else {"q": robot.q_nominal}
    contacts = args.contacts.split(",") if args.contacts else raw.get("contacts")
    mu = args.mu if args.mu is not None else raw.get("mu")
    normals = raw.get("normals")
    if args.slope:
        n_c = len(contacts if contacts is not None else robot.spec.contact_frames)
        normals = np.tile(slope_normal(np.deg2rad(args.slope)), (n_c, 1))
    if "tau" in raw:
        state = make_state(robot, raw["q"], raw["tau"], raw.get("lam"), contacts, mu, normals)
        return state, "given state"
    return static_equilibrium(
        robot, raw["q"], contacts, mu, normals
    ), "static equilibrium, minimum-norm forces"


def cmd_suf(args: argparse.Namespace) -> int:
    """Print the affine SUF of the nominal stance or of a state file."""
    from trajopt.suf import SufBatchSolver, limb_lock_analysis

    robot = load_robot(args.robot)
    state, origin = _state_from_args(robot, args)
    solver = SufBatchSolver(robot, args.frame)
    result = solver.solve(state)
    where = Path(args.state).name if args.state else "nominal stance"
    print(f"Affine SUF (SPEC §3.1) of {robot.name}, {where} ({origin})\n")
    rows = [
        ("rho [N]", result.rho),
        ("status", result.status),
        ("frame", result.frame),
        ("contacts", " ".join(result.contacts) or "-"),
        ("mu", state.mu),
        ("iterations", result.iterations),
        ("primal / dual residual", f"{result.primal_residual:.2e} / {result.dual_residual:.2e}"),
        ("Clarabel solve time [ms]", result.solve_time * 1e3),
        ("total time [ms]", result.wall_time * 1e3),
    ]
    true = None
    if args.true and result.ok:
        from trajopt.true_suf import true_suf_of_state

        true = true_suf_of_state(robot, state, args.tol, frame=args.frame)
        rows += [
            ("true SUF ρ* lower / upper [N] (SPEC §3.2)", f"{true.lower:.3f} / {true.upper:.3f}"),
            ("ρ* status, LPs, time [ms]", f"{true.status}, {true.lps}, {1e3 * true.wall_time:.1f}"),
            ("worst direction", " ".join(f"{x:+.3f}" for x in true.worst_direction)),
        ]
    print(markdown_table(("quantity", "value"), rows))
    if result.violations:
        print("\nThe state violates:\n" + "\n".join(f"- {v}" for v in result.violations))
    if result.binding:
        print("\nBinding constraints (dρ/d margin: N of SUF per N·m of torque or N of force margin):\n")
        print(
            markdown_table(("constraint", "dρ/d margin"), [(b.name, b.sensitivity) for b in result.binding])
        )
    locks = limb_lock_analysis(solver, state) if args.limb_lock and result.ok else []
    if locks:
        print("\nLimb lock (thesis 5.4.4): SUF with one contact limb unable to react:\n")
        print(
            markdown_table(
                ("locked limb", "rho [N]", "drop"),
                [(lk.contact, lk.rho, f"{100 * lk.drop(result.rho):.1f} %") for lk in locks],
            )
        )
    if args.json:
        payload = {
            "robot": robot.name,
            "rho": result.rho,
            "status": result.status,
            "iterations": result.iterations,
            "solve_time": result.solve_time,
            "binding": [b.__dict__ for b in result.binding],
            "violations": list(result.violations),
            "limb_lock": [lk.__dict__ for lk in locks],
            "true_suf": None
            if true is None
            else {"lower": true.lower, "upper": true.upper, "status": true.status, "lps": true.lps},
            "state": state.to_dict(),
        }
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(payload, indent=2) + "\n")
    return 0 if result.ok else 1


def cmd_plan(args: argparse.Namespace) -> int:
    """Plan a task, validate it with Pinocchio, write trajectory, summary, plot and 3-D view."""
    from trajopt.plan_output import write_outputs
    from trajopt.tasks import get_task
    from trajopt.transcription import PlanFailed, SolveOptions, plan
    from trajopt.true_suf import true_suf_bounds
    from trajopt.validation import validate

    task = get_task(args.task)
    if args.slope is not None:
        task = task.with_options(slope_deg=args.slope)
    if args.duration is not None:
        task = task.with_options(duration=args.duration)
    robot = load_robot(args.robot or task.robot)
    options = SolveOptions(max_iter=args.max_iter, print_level=args.ipopt_print_level)
    surrogate = None
    if args.objective == "suf-surrogate":
        from trajopt.problem import InvalidTask
        from trajopt.surrogate_cost import load_surrogate

        if not args.checkpoint:
            raise InvalidTask("the suf-surrogate objective needs --checkpoint PATH (see checkpoints/)")
        surrogate = load_surrogate(robot, args.checkpoint)
    try:
        chain = plan(robot, task, args.objective, args.knots, args.dynamics, options, surrogate)
    except PlanFailed as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 3
    result = chain[-1]
    checks = [validate(r.problem, r.trajectory) for r in chain]
    validation = checks[-1]
    chain_suf = [c.suf_stats["mean"] for c in checks]
    true_bounds = true_suf_bounds(robot, validation.states)
    paths = write_outputs(
        result.problem,
        chain,
        validation,
        Path(args.out),
        chain_suf,
        true_bounds,
        html=not args.no_html,
        meshes=args.meshes,
    )
    print(
        f"{robot.name} · {task.name} · {args.objective} · {result.problem.knots} knots "
        f"({args.dynamics} dynamics)\n"
    )
    rows = [
        (r.objective, r.status, r.iterations, r.wall_time, r.setup_time, m) for r, m in zip(chain, chain_suf)
    ]
    header = ("solve", "status", "iterations", "IPOPT time [s]", "set-up [s]", "exact SUF mean [N]")
    print(markdown_table(header, rows))
    torque = [m for r, m in zip(chain, chain_suf) if r.objective == "torque"]
    if args.objective.startswith("suf-") and torque:
        gain = chain_suf[-1] - torque[0]
        print(
            f"\n{args.objective} vs torque, exact SUF mean along the trajectory: {chain_suf[-1]:.2f} N vs "
            f"{torque[0]:.2f} N ({gain:+.2f} N, {100 * gain / torque[0]:+.1f} %)"
        )
    stats = validation.suf_stats
    checks = [
        ("max dynamics defect (Pinocchio RNEA) [N, N·m]", validation.dynamics_defect),
        ("max configuration defect", validation.configuration_defect),
        ("one-step re-simulation gap (Pinocchio ABA) [m/s]", validation.resimulation_gap),
        ("max pyramid row a·λ [N]", validation.pyramid_violation),
        ("max stance-foot drift [m]", validation.foot_drift),
        ("max EE task error [m]", validation.ee_error),
        ("limit violations (q, v, τ)", ", ".join(f"{v:.2g}" for v in validation.limit_violation.values())),
        ("exact SUF min / mean / max [N]", f"{stats['min']:.2f} / {stats['mean']:.2f} / {stats['max']:.2f}"),
        ("true SUF ρ* min / mean / max [N] (certified lower bound)",
         " / ".join(f"{f(true_bounds[:, 0]):.2f}" for f in (np.nanmin, np.nanmean, np.nanmax))),
    ]  # fmt: skip
    if surrogate is not None:
        predicted = surrogate.predict_trajectory(result.problem, result.trajectory)
        error = predicted - (true_bounds[:, 0] if surrogate.meta.target == "true" else validation.suf)
        checks.append(
            ("surrogate prediction mean [N] (not the SUF)", f"{np.nanmean(predicted):.2f}"),
        )
        checks.append(
            (f"surrogate ({surrogate.meta.target} SUF) error ρ̂ − exact mean / max |·| [N]",
             f"{np.nanmean(error):+.2f} / {np.nanmax(np.abs(error)):.2f}"),
        )  # fmt: skip
    print("\n" + markdown_table(("check", "value"), checks))
    print("\nwritten: " + ", ".join(str(p) for p in paths.values()))
    return 0


def cmd_bench_suf(args: argparse.Namespace) -> int:
    """Benchmark the SUF solver and write a Markdown table."""
    from trajopt.bench import bench_suf, write_bench

    result = bench_suf(load_robot(args.robot), args.states, args.seed, repeats=args.repeats)
    write_bench(result, Path(args.out))
    print(result.table())
    print(f"\nwritten: {args.out} and {Path(args.out).with_suffix('.json')}")
    return 0


def cmd_analyze(args: argparse.Namespace) -> int:
    """Robustness views of a saved trajectory: PNGs, JSON and an HTML 3-D view."""
    from trajopt.analysis import analyse, load_trajectory
    from trajopt.analysis_views import write_analysis

    traj = load_trajectory(args.trajectory)
    a = analyse(traj, tuple(args.frame or ()), args.knot)
    paths = write_analysis(traj, a, Path(args.out))
    p = a.polytope
    rows = [
        ("knots", len(a.t)),
        ("affine SUF min / mean [N]", f"{np.nanmin(a.affine):.2f} / {np.nanmean(a.affine):.2f}"),
        (
            "ρ* lower min / mean [N]",
            f"{np.nanmin(a.true_bounds[:, 0]):.2f} / {np.nanmean(a.true_bounds[:, 0]):.2f}",
        ),
    ]
    rows += [(f"limb lock {c}: mean drop", f"{100 * np.nanmean(d):.1f} %") for c, d in a.limb_drop.items()
             if np.isfinite(d).any()]  # fmt: skip
    rows += [(f"affine SUF at {f}: min / mean [N]", f"{np.nanmin(s):.2f} / {np.nanmean(s):.2f}")
             for f, s in a.frame_suf.items() if np.isfinite(s).any()]  # fmt: skip
    smallest = np.linalg.norm(p.points, axis=1).min()
    rows.append((f"F at knot {p.knot}: affine / ρ* / smallest sampled radius [N]",
                 f"{p.rho_affine:.2f} / {p.rho_true:.2f} / {smallest:.2f}"))  # fmt: skip
    print(f"{traj.robot.name} · {traj.task} · {traj.objective}\n")
    print(markdown_table(("quantity", "value"), rows))
    print("\nwritten: " + ", ".join(str(x) for x in paths.values()))
    return 0


def cmd_bench_true(args: argparse.Namespace) -> int:
    """Benchmark ρ* on random stances and write a Markdown table."""
    from trajopt.bench_true import bench_true_suf, write_bench_true

    robot = load_robot(args.robot)
    out = Path(args.out or f"bench/true_suf-{robot.name}.md")
    print(write_bench_true(bench_true_suf(robot, args.states, args.seed, args.tol), out))
    print(f"written: {out} and {out.with_suffix('.json')}")
    return 0


def cmd_bench_trajopt(args: argparse.Namespace) -> int:
    """Benchmark the transcription on pick-place and write Markdown tables."""
    from trajopt.bench_trajopt import bench_trajopt, tables, write_bench_trajopt

    result = bench_trajopt(load_robot(args.robot), tuple(args.knots))
    write_bench_trajopt(result, Path(args.out))
    print(tables(result))
    print(f"written: {args.out} and {Path(args.out).with_suffix('.json')}")
    return 0


def register(sub, bench_sub) -> None:
    """Add this layer's sub-commands to the ``suf`` parser and its ``bench`` group."""
    p = sub.add_parser("robots", help="list registered robots")
    p.add_argument("--robot", action="append", help=ROBOT_HELP + " (repeatable)")
    p.set_defaults(func=cmd_robots)

    p = sub.add_parser("suf", help="affine SUF of the nominal stance or of a state JSON")
    p.add_argument("--robot", default=DEFAULT_ROBOT, help=ROBOT_HELP)
    p.add_argument(
        "--state",
        help="JSON with q and optional tau, lam, contacts, mu, normals; "
        "without tau, forces and torques come from static equilibrium",
    )
    p.add_argument("--contacts", help="comma-separated contact frames (default: all)")
    p.add_argument("--mu", type=float, help="friction coefficient (default: the robot's)")
    p.add_argument("--slope", type=float, default=0.0, help="ground slope [deg] for every contact")
    p.add_argument("--frame", help="frame where the force acts (default: the EE)")
    p.add_argument("--limb-lock", action="store_true", help="also lock each contact limb in turn")
    p.add_argument("--true", action="store_true", help="also certify bounds of the true SUF ρ* (SPEC §3.2)")
    p.add_argument("--tol", type=float, default=0.05, help="--true: gap upper − lower to stop at [N]")
    p.add_argument("--json", help="also write the result to this JSON file")
    p.set_defaults(func=cmd_suf)

    p = sub.add_parser("plan", help="optimise a task's trajectory and check it (SPEC §4–5)")
    p.add_argument("--robot", help=ROBOT_HELP + " (default: the task's robot)")
    p.add_argument(
        "--task",
        default="pick-place",
        help="arm-line, pick-place, pick-place-ramp, hand-wheel, leg-lift, footstep",
    )
    p.add_argument(
        "--objective", default="torque", choices=("feasible", "torque", "suf-exact", "suf-surrogate")
    )
    p.add_argument("--checkpoint", help="suf-surrogate: checkpoint folder (e.g. checkpoints/anymal_kinova)")
    p.add_argument("--knots", type=int, help="number of knots M (default: the task's)")
    p.add_argument("--duration", type=float, help="motion duration [s] (default: the task's)")
    p.add_argument("--slope", type=float, help="ground slope [deg] (pick-place-ramp)")
    p.add_argument("--dynamics", default="inverse", choices=("inverse", "forward"))
    p.add_argument("--max-iter", type=int, default=3000, help="IPOPT iteration limit per solve")
    p.add_argument("--ipopt-print-level", type=int, default=0)
    p.add_argument("--no-html", action="store_true", help="skip the 3-D HTML animation")
    p.add_argument("--meshes", action="store_true", help="embed the visual meshes in the HTML (~100 MB)")
    p.add_argument("--out", default="out/plan", help="output folder")
    p.set_defaults(func=cmd_plan)

    p = sub.add_parser("analyze", help="robustness views of a saved trajectory (PNG, JSON, HTML)")
    p.add_argument("trajectory", help="trajectory.npz written by suf plan (or its folder)")
    p.add_argument("--frame", action="append", help="frame for the SUF-along-the-body view (repeatable)")
    p.add_argument("--knot", type=int, help="knot of the force-polytope view (default: smallest affine SUF)")
    p.add_argument("--out", required=True, help="output folder")
    p.set_defaults(func=cmd_analyze)

    p = bench_sub.add_parser("suf", help="SUF solve time and batch throughput")
    p.add_argument("--robot", default=DEFAULT_ROBOT, help=ROBOT_HELP)
    p.add_argument("--states", type=int, default=1000)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--repeats", type=int, default=3, help="timed passes over the states; the best is kept")
    p.add_argument("--out", default="bench/suf.md")
    p.set_defaults(func=cmd_bench_suf)
    p = bench_sub.add_parser("true-suf", help="LPs and time of the certified true SUF ρ* (SPEC §3.2)")
    p.add_argument("--robot", default=DEFAULT_ROBOT, help=ROBOT_HELP)
    p.add_argument("--states", type=int, default=500)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--tol", type=float, default=0.05, help="certified gap upper − lower [N]")
    p.add_argument("--out", help="default: bench/true_suf-ROBOT.md")
    p.set_defaults(func=cmd_bench_true)
    p = bench_sub.add_parser("trajopt", help="trajectory optimisation timings on pick-place")
    p.add_argument("--robot", default=DEFAULT_ROBOT, help=ROBOT_HELP)
    p.add_argument("--knots", type=int, nargs="+", default=[11, 21, 41])
    p.add_argument("--out", default="bench/trajopt.md")
    p.set_defaults(func=cmd_bench_trajopt)
