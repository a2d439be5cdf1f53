"""``suf bench ...``: every benchmark command; each writes a Markdown table and its JSON.

The benchmarks themselves live in :mod:`bench`, one module each.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from bench.files import add_out_file, guarded, write_atomic
from surrogate.errors import InvalidConfig
from training.cli.common import (
    DEFAULT_ROBOT,
    ROBOT_HELP,
    knot_count,
    nonnegative_int,
    positive_float,
    positive_int,
    seed_int,
)
from trajopt.defaults import DEFAULTS
from trajopt.measures import get_target
from trajopt.model.robots import load_robot
from trajopt.transcription.problem import SURROGATE_FORMS


def _default_out(stem: str):
    """``--out``'s default ``bench/STEM-ROBOT.md``, named after the robot (``guarded``'s ``default``)."""
    return lambda args: f"bench/{stem}-{load_robot(args.robot).name}.md"


def cmd_bench_suf(args: argparse.Namespace) -> int:
    """Benchmark the SUF solver and write a Markdown table."""
    from bench.suf_solver import bench_suf, write_bench

    result = bench_suf(load_robot(args.robot), args.states, args.seed, repeats=args.repeats)
    write_bench(result, Path(args.out))
    print(result.table())
    print(f"\nwritten: {args.out} and {Path(args.out).with_suffix('.json')}")
    return 0


def cmd_bench_true(args: argparse.Namespace) -> int:
    """Benchmark ρ* on random stances and write a Markdown table."""
    from bench.rho_star import bench_true_suf, write_bench_true

    robot = load_robot(args.robot)
    out = Path(args.out or f"bench/true_suf-{robot.name}.md")
    print(write_bench_true(bench_true_suf(robot, args.states, args.seed, args.tol), out))
    print(f"written: {out} and {out.with_suffix('.json')}")
    return 0


def cmd_bench_vertex(args: argparse.Namespace) -> int:
    """The vertex rule against the affine SUF and ρ* on random stances; writes a Markdown table."""
    from bench.vertex import bench_vertex, write_bench_vertex

    robot = load_robot(args.robot)
    out = Path(args.out or f"bench/vertex-{robot.name}.md")
    print(write_bench_vertex(bench_vertex(robot, args.states, args.seed, tuple(args.directions),
                                          progress=not args.quiet), out))  # fmt: skip
    print(f"written: {out} and {out.with_suffix('.json')}")
    return 0


def cmd_bench_chapter3(args: argparse.Namespace) -> int:
    """The thesis' chapter-3 comparison (g_A–g_F on panda); writes Markdown, JSON and a PNG."""
    from bench.chapter3 import Chapter3Config, run_chapter3, tables, write_chapter3

    checkpoints = tuple(None if c == "none" else c for c in args.cone_checkpoint)
    cfg = Chapter3Config(
        payload_spec=args.payload_spec, random_pairs=args.pairs, cone_checkpoints=checkpoints
    )
    result = run_chapter3(cfg, progress=not args.quiet)
    out = Path(args.out)
    write_chapter3(result, out)
    print(tables(result))
    print(f"written: {out}, {out.with_suffix('.json')} and {out.with_suffix('.png')}")
    return 0


def cmd_bench_trajopt(args: argparse.Namespace) -> int:
    """Benchmark the transcription on pick-place and write Markdown tables."""
    from bench.transcription import bench_trajopt, tables, write_bench_trajopt

    robot = load_robot(args.robot)
    surrogate = None
    if "suf-surrogate" in args.objectives:
        from trajopt.transcription.objectives.suf_surrogate import load_surrogate

        surrogate = load_surrogate(robot, _robot_checkpoint(robot, args.checkpoint))

    def say(text: str) -> None:
        print(f"… {text}", flush=True)

    result = bench_trajopt(robot, tuple(args.knots), tuple(args.tasks), tuple(args.objectives), surrogate,
                           refine=not args.no_refine, progress=say)  # fmt: skip
    out = Path(args.out)
    write_bench_trajopt(result, out)
    print(tables(result))
    print(f"written: {out}, {out.with_suffix('.json')} and {out.with_suffix('.png')}")
    return 0


def _robot_checkpoint(robot, checkpoint: str | None, none_ok: bool = False) -> str:
    """``--checkpoint``, else the robot's own ``checkpoints/NAME`` (never another robot's)."""
    if checkpoint:
        return checkpoint
    default = Path("checkpoints") / robot.name
    if not (default / "manifest.json").is_file():
        raise InvalidConfig(f"no checkpoint of {robot.name} at {default}: pass --checkpoint PATH"
                            + (" (or --checkpoint none)" if none_ok else ""))  # fmt: skip
    return str(default)


def _keyed_paths(specs: list[str] | None, robots: list[str], option: str) -> dict[str, str]:
    """``ROBOT=PATH`` options by robot key; ROBOT is the --robot text or the robot's name.

    A bare PATH is the only robot's; a key that names no robot of the run is refused.
    """
    if not specs:
        return {}
    names = {load_robot(r).name: r for r in robots}
    keyed = {}
    for spec in specs:
        key, sep, path = spec.partition("=")
        if not sep:
            if len(robots) != 1:
                raise InvalidConfig(f"{option} {spec}: give ROBOT=PATH when comparing several robots "
                                    f"({', '.join(robots)})")  # fmt: skip
            key, path = robots[0], spec
        robot = key if key in robots else names.get(key)
        if robot is None or not path:
            raise InvalidConfig(f"{option} {spec}: ROBOT must be one of the compared robots "
                                f"({', '.join(sorted({*robots, *names}))}) and PATH not empty")  # fmt: skip
        keyed[robot] = path
    return keyed


def cmd_bench_levers(args: argparse.Namespace) -> int:
    """Each lever against the iteration growth of suf-exact (and suf-surrogate with a checkpoint)."""
    from bench.levers import LEVERS, SURROGATE_LEVERS, bench_levers, tables, write_bench_levers

    robot = load_robot(args.robot)
    levers, surrogate = LEVERS, None
    if args.checkpoint != "none":
        from trajopt.transcription.objectives.suf_surrogate import load_surrogate

        surrogate = load_surrogate(robot, _robot_checkpoint(robot, args.checkpoint, none_ok=True))
        levers = LEVERS + SURROGATE_LEVERS
    levers = tuple(lever for lever in levers if not any(text in lever.name for text in args.without))
    result = bench_levers(robot, tuple(args.knots), tuple(args.tasks), levers, surrogate,
                          lambda text: print(f"… {text}", flush=True), args.max_iter)  # fmt: skip
    out = Path(args.out)
    write_bench_levers(result, out)
    print(tables(result))
    print(f"written: {out} and {out.with_suffix('.json')}")
    return 0


def cmd_bench_gap(args: argparse.Namespace) -> int:
    """Write the ρ* vs affine gap report of datasets labelled with both."""
    from bench.gap import write_gap

    print(write_gap(args.data, Path(args.out)))
    print(f"written: {args.out}, its .json and .png")
    return 0


def cmd_bench_compare(args: argparse.Namespace) -> int:
    """Run the comparison and write bench/compare.md and .json."""
    from pathlib import Path

    from bench.compare import CompareConfig, run_compare, tables, true_tables, write_compare
    from datagen.instances import InstanceSamplerConfig

    of_rho_star = get_target(args.target).of_rho_star
    directions = tuple(args.directions) if args.directions else ((12, 42) if of_rho_star else ())
    cfg = CompareConfig(instances=args.instances, knots=args.knots, target=args.target,
                        vertex_directions=directions)  # fmt: skip
    if args.robot:  # a robot of a spec file: its tasks, and checkpoints/NAME unless given
        for r in args.robot:
            if r not in cfg.tasks:
                robot = load_robot(r)
                cfg.tasks[r] = InstanceSamplerConfig().task_names(robot)
                cfg.checkpoints[r] = f"checkpoints/{robot.name}"
        cfg.tasks = {r: cfg.tasks[r] for r in args.robot}
    if args.task:
        cfg.tasks = {r: tuple(args.task) for r in cfg.tasks}
    robots = list(cfg.tasks)
    cfg.checkpoints.update(_keyed_paths(args.checkpoint, robots, "--checkpoint"))
    cfg.true_checkpoints.update(_keyed_paths(args.true_checkpoint, robots, "--true-checkpoint"))
    if args.no_true:
        if of_rho_star:
            raise InvalidConfig("--no-true drops the ρ* surrogate that --target true compares")
        cfg.true_checkpoints = {}
    result = run_compare(cfg, progress=not args.quiet)
    write_compare(result, Path(args.out))
    print(true_tables(result) if of_rho_star else tables(result))
    print(f"written: {args.out} and {Path(args.out).with_suffix('.json')}")
    return 0


def cmd_bench_rounds(args: argparse.Namespace) -> int:
    """Summarise exploitation-gap rounds and write a Markdown table."""
    from bench.rounds import rounds_table

    text = rounds_table(args.data, args.target)
    write_atomic(args.out, "# Exploitation gap by round (`suf bench rounds`)\n\n" + text + "\n")
    print(text)
    print(f"\nwritten: {args.out}")
    return 0


def cmd_bench_surrogate_speed(args: argparse.Namespace) -> int:
    """Time the learned planner's forms against torque and suf-exact; write the Markdown table."""
    from bench.surrogate_speed import bench_surrogate_speed, write_surrogate_speed

    rows = bench_surrogate_speed(tuple(args.knots), tuple(args.forms), progress=not args.quiet)
    print(write_surrogate_speed(rows, Path(args.out)))
    print(f"written: {args.out} and {Path(args.out).with_suffix('.json')}")
    return 0


def cmd_bench_ablation(args: argparse.Namespace) -> int:
    """Run the fidelity ablation and write its Markdown table and JSON."""
    from bench.ablation import AblationConfig, Variant, run_ablation, write_ablation
    from datagen.instances import InstanceSamplerConfig

    tasks = tuple(args.task) if args.task else InstanceSamplerConfig().task_names(load_robot(args.robot))
    variants = [Variant.parse(v) for v in args.variant]
    cfg = AblationConfig(args.robot, tasks, variants, args.instances, args.knots)
    print(write_ablation(run_ablation(cfg, progress=not args.quiet), Path(args.out)))
    print(f"written: {args.out} and {Path(args.out).with_suffix('.json')}")
    return 0


def cmd_bench_results(args: argparse.Namespace) -> int:
    """Assemble docs/RESULTS.md from the benchmark tables on disk."""
    from bench.results import write_results

    print(f"written: {write_results(Path(args.root), Path(args.out))}")
    return 0


def register(sub, bench_sub) -> None:
    """Add ``suf bench suf|true-suf|vertex|chapter3|trajopt|gap|compare|rounds``."""
    p = bench_sub.add_parser("suf", help="SUF solve time and batch throughput")
    p.add_argument("--robot", default=DEFAULT_ROBOT, help=ROBOT_HELP)
    p.add_argument("--states", type=positive_int, default=1000, help="random stances to time")
    p.add_argument("--seed", type=seed_int, default=0, help="stance sampler seed")
    p.add_argument(
        "--repeats", type=positive_int, default=3, help="timed passes over the states; the best is kept"
    )
    add_out_file(p, "bench/suf.md", help="Markdown table (its JSON beside it)")
    p.set_defaults(func=guarded(cmd_bench_suf, (".json",)), outputs={"out": "file"})

    p = bench_sub.add_parser(
        "true-suf", help="LPs and time of the certified true SUF ρ* (docs/DESIGN.md §3.2)"
    )
    p.add_argument("--robot", default=DEFAULT_ROBOT, help=ROBOT_HELP)
    p.add_argument(
        "--states", type=positive_int, default=500, help="random stances (a quarter with a lifted foot)"
    )
    p.add_argument("--seed", type=seed_int, default=0, help="stance sampler seed")
    p.add_argument(
        "--tol", type=positive_float, default=DEFAULTS.rho_star_tol, help="certified gap upper − lower [N]"
    )
    add_out_file(p, None, "default: bench/true_suf-ROBOT.md")
    p.set_defaults(
        func=guarded(cmd_bench_true, (".json",), _default_out("true_suf")), outputs={"out": "file"}
    )

    p = bench_sub.add_parser("vertex", help="the vertex rule vs the affine SUF and ρ* (docs/DESIGN.md §3.4)")
    p.add_argument("--robot", default=DEFAULT_ROBOT, help=ROBOT_HELP)
    p.add_argument(
        "--states", type=positive_int, default=200, help="random stances (a quarter with a lifted foot)"
    )
    p.add_argument("--seed", type=seed_int, default=0, help="stance sampler seed")
    p.add_argument("--directions", type=int, nargs="+", choices=(12, 42, 162, 642), default=[12, 42, 162],
                   help="polytopes (vertex counts)")  # fmt: skip
    add_out_file(p, None, "default: bench/vertex-ROBOT.md")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(
        func=guarded(cmd_bench_vertex, (".json",), _default_out("vertex")), outputs={"out": "file"}
    )

    p = bench_sub.add_parser("chapter3", help="the thesis' g_A–g_F objectives on panda (docs/DESIGN.md §4.1)")
    p.add_argument("--payload-spec", default="bench/specs/panda-2kg.toml", help="the robot with its payload")
    p.add_argument(
        "--pairs", type=nonnegative_int, default=5, help="random target pairs besides the fixed one"
    )
    cone = ["checkpoints/panda-cone", "checkpoints/panda-2kg-cone"]
    p.add_argument("--cone-checkpoint", nargs=2, default=cone, metavar=("PLAIN", "PAYLOAD"),
                   help="g_F surrogates without and with the payload ('none': no g_F row)")  # fmt: skip
    add_out_file(p, "bench/chapter3.md", help="Markdown report (JSON and PNG beside it)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=guarded(cmd_bench_chapter3, (".json", ".png")), outputs={"out": "file"})

    p = bench_sub.add_parser("trajopt", help="growth of trajectory optimisation with the horizon")
    p.add_argument("--robot", default=DEFAULT_ROBOT, help=ROBOT_HELP)
    p.add_argument("--knots", type=knot_count, nargs="+", default=[11, 21, 41, 81], help="knot counts to run")
    p.add_argument("--tasks", nargs="+", default=["pick-place", "hand-wheel"], help="registered tasks")
    p.add_argument("--objectives", nargs="+", default=["torque", "suf-exact", "suf-surrogate"],
                   help="objectives (each with its warm-start chain)")  # fmt: skip
    p.add_argument("--checkpoint", help="surrogate of suf-surrogate (default: checkpoints/ROBOT)")
    p.add_argument("--no-refine", action="store_true", help="skip the coarse-to-fine chains")
    add_out_file(p, "bench/trajopt.md", help="Markdown table (its JSON beside it)")
    p.set_defaults(func=guarded(cmd_bench_trajopt, (".json", ".png")), outputs={"out": "file"})

    p = bench_sub.add_parser("levers", help="each lever against the SUF objectives' iteration growth")
    p.add_argument("--robot", default=DEFAULT_ROBOT, help=ROBOT_HELP)
    p.add_argument("--knots", type=knot_count, nargs="+", default=[11, 41, 81], help="knot counts to run")
    p.add_argument("--tasks", nargs="+", default=["pick-place", "hand-wheel"], help="registered tasks")
    p.add_argument("--checkpoint", help="surrogate of the suf-surrogate levers (default: checkpoints/ROBOT; "
                   "'none': suf-exact only)")  # fmt: skip
    p.add_argument("--max-iter", type=positive_int, default=500, help="IPOPT iterations per lever solve")
    p.add_argument("--without", nargs="+", default=[], metavar="TEXT",
                   help="leave out the levers whose name contains TEXT ('variable scaling')")  # fmt: skip
    add_out_file(p, "bench/levers.md", help="Markdown table (its JSON beside it)")
    p.set_defaults(func=guarded(cmd_bench_levers, (".json",)), outputs={"out": "file"})

    p = bench_sub.add_parser("gap", help="gap (ρ* − ρ_affine)/ρ* of datasets labelled --label both")
    p.add_argument("--data", nargs="+", required=True, help="dataset folders (stances and plans, any robots)")
    add_out_file(p, "bench/gap.md", help="Markdown report (JSON and PNG beside it)")
    p.set_defaults(func=guarded(cmd_bench_gap, (".json", ".png")), outputs={"out": "file"})

    p = bench_sub.add_parser(
        "compare", help="surrogate planner vs exact bilevel formulation (held-out tasks)"
    )
    p.add_argument("--robot", action="append",
                   help=ROBOT_HELP + " (repeatable; default: anymal_kinova and panda)")  # fmt: skip
    p.add_argument("--task", action="append", help="override the tasks (default: the §5 set per robot)")
    p.add_argument("--checkpoint", action="append",
                   help="ROBOT=PATH, ROBOT its --robot text or name; PATH alone for one robot "
                   "(default: checkpoints/ROBOT)")  # fmt: skip
    p.add_argument("--true-checkpoint", action="append",
                   help="ROBOT=PATH of the ρ* surrogate (default: checkpoints/ROBOT-true)")  # fmt: skip
    p.add_argument("--no-true", action="store_true", help="skip the suf-surrogate-true objective")
    p.add_argument("--target", choices=("affine", "true"), default="affine",
                   help="affine: every surrogate, judged mainly by the affine SUF; true: the ρ* comparison "
                   "(torque, suf-exact, suf-vertex, suf-surrogate-true), DESIGN §3.4")  # fmt: skip
    p.add_argument("--directions", type=int, nargs="+", choices=(12, 42, 162, 642),
                   help="suf-vertex polytopes to add (default with --target true: 12 42)")  # fmt: skip
    p.add_argument(
        "--instances",
        type=positive_int,
        default=DEFAULTS.compare_instances,
        help="held-out instances per task",
    )
    p.add_argument(
        "--knots", type=knot_count, default=DEFAULTS.compare_knots, help="knots of every held-out instance"
    )
    add_out_file(p, "bench/compare.md", help="Markdown report (its JSON beside it)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=guarded(cmd_bench_compare, (".json",)), outputs={"out": "file"})

    p = bench_sub.add_parser("rounds", help="exploitation gap of suf-surrogate plan datasets, one per round")
    p.add_argument("--data", nargs="+", required=True, help="datasets of suf-surrogate plans, in round order")
    p.add_argument("--target", choices=("affine", "true"), default="affine",
                   help="the label the planning checkpoints learned (the error is against it)")  # fmt: skip
    add_out_file(p, "bench/rounds.md", help="Markdown table")
    p.set_defaults(func=guarded(cmd_bench_rounds, ()), outputs={"out": "file"})

    p = bench_sub.add_parser(
        "surrogate-speed", help="the learned planner's forms against torque and suf-exact"
    )
    p.add_argument("--knots", type=knot_count, nargs="+", default=[11, 21, 41], help="knot counts to run")
    p.add_argument("--forms", nargs="+", default=list(SURROGATE_FORMS), choices=SURROGATE_FORMS,
                   help="surrogate forms to compare")  # fmt: skip
    add_out_file(p, "bench/surrogate_speed.md", help="Markdown table (its JSON beside it)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=guarded(cmd_bench_surrogate_speed, (".json",)), outputs={"out": "file"})

    p = bench_sub.add_parser("ablation", help="fidelity techniques of the learned planner, one row each")
    p.add_argument("--robot", required=True, help=ROBOT_HELP)
    p.add_argument("--task", action="append", help="tasks (default: the robot's registered tasks)")
    p.add_argument("--variant", action="append", required=True,
                   help="LABEL=CHECKPOINT[,members=N][,kappa=K][,trust=B] (repeatable)")  # fmt: skip
    p.add_argument("--instances", type=positive_int, default=5, help="held-out instances per task")
    p.add_argument("--knots", type=knot_count, default=DEFAULTS.compare_knots, help="knots per instance")
    add_out_file(p, "bench/ablation.md", help="Markdown report (its JSON beside it)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=guarded(cmd_bench_ablation, (".json",)), outputs={"out": "file"})

    p = bench_sub.add_parser("results", help="assemble docs/RESULTS.md from the tables the benchmarks wrote")
    p.add_argument("--root", default=".", help="project folder holding bench/ and checkpoints/")
    add_out_file(p, "docs/RESULTS.md", help="the results page to write")
    p.set_defaults(func=guarded(cmd_bench_results, ()), outputs={"out": "file"})
