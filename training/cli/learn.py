"""``suf learn``: datagen → train → rounds of the surrogate's own plans, for any robot, resumable."""

from __future__ import annotations

import argparse
import contextlib
import os
import sys
from pathlib import Path

from datagen.backends import BACKENDS, check_backend, ray_session
from surrogate.checkpoint import PLANNING_MAX
from surrogate.errors import InvalidConfig, SolverFailed
from training.cli.common import (
    ROBOT_HELP,
    bounded_float,
    bounded_int,
    nonnegative_float,
    nonnegative_int,
    positive_float,
    seed_int,
)
from training.cli.datagen import add_cone_arguments, check_cone_options, cone_of
from training.cli.threads import add_threads_argument
from training.learning.config import (
    MAX_GRADIENTS,
    MAX_LAYERS,
    MAX_MEMBERS,
    MAX_PLANS,
    MAX_ROUNDS,
    MAX_STANCES,
    MAX_WIDTH,
)
from trajopt.measures import get_target, target_names
from trajopt.model.robots import load_robot


def _defaults():
    """LearnConfig's defaults (torch-free, as the other commands' help)."""
    from training.learning.config import LearnConfig

    return LearnConfig(robot="-")


def cmd_learn(args: argparse.Namespace) -> int:
    """Run (or continue) the loop, print the rounds table, ship the best measured round to --out."""
    from surrogate.files import check_replaceable
    from surrogate.manifest import is_checkpoint_folder
    from training.learning.config import LearnConfig
    from training.learning.learn import validate

    check_backend(args.backend, args.address)
    measure = get_target(args.target)
    check_cone_options(args, measure.needs_cone, "--target cone")
    out = Path(args.out)
    check_replaceable(out, "checkpoint", is_checkpoint_folder, args.overwrite)
    robot = load_robot(args.robot)  # a bad robot or spec fails here, before any work
    cfg = LearnConfig(
        robot=args.robot, target=args.target, tasks=tuple(args.tasks or ()), stances=args.stances,
        plans=args.plans, round_plans=args.round_plans, max_rounds=args.max_rounds,
        hidden=tuple(args.hidden), members=args.members, kappa=args.kappa, trust_weight=args.trust_weight,
        plan_weight=args.plan_weight, error_tol=args.error_tol, seed=args.seed, gradients=args.gradients,
        sobolev=args.sobolev, cone=cone_of(args) if measure.needs_cone else None, concave=args.concave,
    )  # fmt: skip
    validate(cfg, robot)
    suffix = measure.suffix + ("-concave" if args.concave else "")
    work = Path(args.work or Path("out") / "learn" / (robot.name + suffix))
    _check_apart(out, work)
    try:
        return _run(args, cfg, robot, out, work)
    except SolverFailed as exc:  # it ran, and failed or found nothing to ship: exit 3
        print(f"error: {exc}", file=sys.stderr)
        return 3


def _check_apart(out: Path, work: Path) -> None:
    """--out and --work are separate folders, neither inside the other (shipping replaces --out whole)."""
    a, b = out.resolve(), work.resolve()
    if a == b or a in b.parents or b in a.parents:
        raise InvalidConfig(f"--out {out} and --work {work} overlap; give the checkpoint a folder of its own")


def _cluster(args: argparse.Namespace, workers: int):
    """``--backend ray``: the Ray cluster of the run (joined now, shut down at its end); else no cluster."""
    return ray_session(workers, args.address) if args.backend == "ray" else contextlib.nullcontext()


def _run(args: argparse.Namespace, cfg, robot, out: Path, work: Path) -> int:
    """The loop and the ship under the locks of --work and --out, held for the whole run."""
    from surrogate.files import exclusive
    from training.learning.learn import LearnRun, learn
    from training.learning.rounds import choose_round, rounds_markdown
    from training.learning.ship import ship

    workers = args.workers or max(1, os.cpu_count() or 1)
    # a second writer is refused at once; Ray is joined before --work is written, for the whole run
    with exclusive(work, "--work"), exclusive(out, "--out"), _cluster(args, workers) as ray:
        run = LearnRun(cfg, work, workers, 60.0 * args.budget_min, progress=not args.quiet,
                       backend=args.backend, address=args.address, ray=ray)  # fmt: skip
        rounds = learn(run)
        choose_round(rounds, cfg.target, run.work, args.ship_below_torque)  # exit 3: --out untouched
        chosen = ship(run, rounds, out, args.overwrite, args.ship_below_torque)
    print(f"\n{robot.name} · suf learn · target {cfg.target} · {run.elapsed() / 60:.1f} min this run\n")
    print(rounds_markdown([{**r, "shipped": r["round"] == chosen["round"]} for r in rounds]))
    if "budget" in run.steps:
        before = run.steps["budget"]["stopped before round"]
        print(f"\nstopped by the budget ({args.budget_min:g} min) before round {before}")
    met = chosen["mean abs(ρ̂−ρ) [N]"] <= cfg.error_tol
    share, err = 100 * chosen["share of exact gain"], chosen["mean abs(ρ̂−ρ) [N]"]
    realised = (f"share of the exact gain {share:.0f} %" if get_target(cfg.target).exact_reference
                else f"gain over torque {chosen['gain over torque [N]']:.2f} N")  # fmt: skip
    print(f"\nshipped round {chosen['round']}: {realised}, error on its own plans "
          f"{err:.2f} N ({'≤' if met else '>'} {cfg.error_tol:g} N), {chosen['below torque']} of "
          f"{chosen['compared']} plans below torque")  # fmt: skip
    print(f"written: {out}/model.pt, card.md, rounds.md, parity.png (work: {work})")
    return 0


def register(sub, bench_sub) -> None:
    """Add ``suf learn``."""
    d = _defaults()
    p = sub.add_parser("learn", help="datagen → train → rounds on the surrogate's own plans, for any robot")
    p.add_argument("--robot", required=True, help=ROBOT_HELP)
    p.add_argument("--out", required=True, help="checkpoint folder to ship, e.g. checkpoints/NAME")
    p.add_argument(
        "--work",
        help="datasets, round checkpoints and learn.json (default: out/learn/ROBOT, "
        "with -TARGET and -concave when set)",
    )
    p.add_argument("--target", choices=target_names(), default=d.target,
                   help="affine SUF, true SUF ρ* (DESIGN §3), cone volume (§4.1, fixed base), "
                   "or ρ_best (§3.5)")  # fmt: skip
    add_cone_arguments(p)
    p.add_argument("--tasks", nargs="+", help="tasks to plan (default: the robot's registered tasks)")
    p.add_argument("--budget-min", type=positive_float, default=60.0,
                   help="stop before a round that would end after this many minutes (this run)")  # fmt: skip
    p.add_argument("--workers", type=nonnegative_int, default=0,
                   help="datagen and round-plan workers (default: all cores; ray: a local cluster's CPUs)")
    p.add_argument("--backend", choices=BACKENDS, default="process",
                   help="where the datasets and every round's plans are built: local processes or a Ray "
                   "cluster (joined once for the run)")  # fmt: skip
    p.add_argument("--address", help="ray: the cluster's address, e.g. auto or HOST:PORT (default: start a "
                   "local one)")  # fmt: skip
    p.add_argument("--stances", type=bounded_int(1, MAX_STANCES), default=d.stances,
                   help="random stances labelled")  # fmt: skip
    p.add_argument("--plans", type=bounded_int(1, MAX_PLANS), default=d.plans,
                   help="task instances (torque, suf-exact)")  # fmt: skip
    p.add_argument("--round-plans", type=bounded_int(1, MAX_PLANS), default=d.round_plans,
                   help="fresh task instances planned by each round's surrogate")  # fmt: skip
    p.add_argument("--max-rounds", type=bounded_int(1, MAX_ROUNDS), default=d.max_rounds, help="most rounds")
    p.add_argument("--hidden", type=bounded_int(1, MAX_WIDTH), nargs="+", default=list(d.hidden),
                   help=f"hidden widths (at most {MAX_LAYERS} layers)")  # fmt: skip
    p.add_argument("--members", type=bounded_int(1, MAX_MEMBERS), default=d.members, help="ensemble size K")
    p.add_argument("--concave", action="store_true",
                   help="networks concave in the torques and forces by design (DESIGN §7.2)")  # fmt: skip
    p.add_argument("--kappa", type=bounded_float(0.0, PLANNING_MAX), default=d.kappa,
                   help="planning cost: mean − kappa · spread of the ensemble")  # fmt: skip
    p.add_argument("--trust-weight", type=bounded_float(0.0, PLANNING_MAX), default=d.trust_weight,
                   help="planning cost: β of the trust-region penalty [N]")  # fmt: skip
    p.add_argument("--plan-weight", type=positive_float, default=d.plan_weight, help="plan rows' loss weight")
    p.add_argument(
        "--error-tol", type=positive_float, default=d.error_tol,
        help="[N] stop once the error on its own plans is below this and the gain stops rising",
    )  # fmt: skip
    p.add_argument("--gradients", type=bounded_int(0, MAX_GRADIENTS), default=d.gradients,
                   help="directional derivatives of the SUF labelled per row (envelope theorem)")  # fmt: skip
    p.add_argument("--sobolev", type=nonnegative_float, default=d.sobolev,
                   help="weight of the gradient-label loss (needs --gradients)")  # fmt: skip
    p.add_argument("--seed", type=seed_int, default=d.seed, help="seed of every dataset and network")
    p.add_argument("--overwrite", action="store_true",
                   help="replace a checkpoint in --out whole (never another kind of folder)")  # fmt: skip
    p.add_argument("--ship-below-torque", action="store_true",
                   help="ship the best measured round even if it planned below torque on some of its own "
                   "plans (otherwise such rounds are not shipped, and without another, exit 3)")  # fmt: skip
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    add_threads_argument(p)
    p.set_defaults(func=cmd_learn, outputs={"out": "folder", "work": "folder"})
