"""``suf datagen``: label stances or optimised plans with the exact SUF, into a dataset folder."""

from __future__ import annotations

import argparse
import os
import sys

from datagen.config import (
    DEFAULT_SHARD_SIZE,
    MAX_GRADIENTS,
    MAX_SAMPLES,
    MAX_SHARD_SIZE,
    MAX_SHARDS,
    DatagenConfig,
)
from datagen.instances import InstanceSamplerConfig
from datagen.labels import LABELS, TRUE_LABELS, needs_cone
from datagen.run import generate
from surrogate.errors import InvalidConfig
from training.cli.common import (
    DEFAULT_ROBOT,
    ROBOT_HELP,
    bounded_float,
    bounded_int,
    finite_float,
    positive_float,
    seed_int,
)
from trajopt.defaults import DEFAULTS
from trajopt.metrics.cone_volume import MAX_FACES, MIN_FACES
from trajopt.reports.tables import markdown_table
from trajopt.transcription.objectives import objective_names

DATAGEN_OBJECTIVES = DatagenConfig.__dataclass_fields__["objectives"].default
MAX_WORKERS = 1024
"""Most worker processes (each one a Python process with the robot loaded)."""
MAX_ITER = 10**6
"""Largest IPOPT iteration limit (IPOPT reads it as a 32-bit integer)."""


PLAN_OPTIONS = {"objective": "--objective", "checkpoint": "--checkpoint", "task": "--task",
                "max_iter": "--max-iter"}  # fmt: skip
"""Options of the plans source only (``dest``: flag); their parser default is None (not given)."""


def check_applicable(args: argparse.Namespace) -> None:
    """:class:`InvalidConfig` for an option given that this source or label does not use."""
    if args.source != "plans":
        given = [flag for dest, flag in PLAN_OPTIONS.items() if getattr(args, dest) is not None]
        if given:
            raise InvalidConfig(f"{given[0]} applies to --source plans only, not --source {args.source}")
    if args.source == "dataset" and args.samples is not None:
        raise InvalidConfig("--samples does not apply to --source dataset: every row of --from is "
                            "re-labelled")  # fmt: skip
    if args.tol is not None and args.label not in TRUE_LABELS:
        raise InvalidConfig(f"--tol is the certified gap of ρ*, which --label {args.label} does not compute "
                            f"(use --label {' or '.join(TRUE_LABELS)})")  # fmt: skip
    check_cone_options(args, needs_cone(args.label), "--label cone")


def check_cone_options(args: argparse.Namespace, applies: bool, where: str) -> None:
    """:class:`InvalidConfig` for a ``--cone-*`` option given where no cone is labelled."""
    given = [f"--{k.replace('_', '-')}" for k in CONE_DEFAULTS if getattr(args, k) is not None]
    if given and not applies:
        raise InvalidConfig(f"{given[0]} applies only with {where}")


def cmd_datagen(args: argparse.Namespace) -> int:
    """Generate (or resume) a dataset and print its counts."""
    if args.source != "dataset" and not args.samples:
        raise InvalidConfig(f"--samples N (N >= 1) is required with --source {args.source}")
    if (args.source == "dataset") != (args.parent is not None):
        print("error: --source dataset needs --from DIR, and --from needs --source dataset", file=sys.stderr)
        return 2
    check_applicable(args)
    cfg = DatagenConfig(
        robot=args.robot, source=args.source, samples=args.samples or 0, seed=args.seed,
        shard_size=args.shard_size, objectives=tuple(args.objective or DATAGEN_OBJECTIVES),
        checkpoint=args.checkpoint, max_iter=args.max_iter or DEFAULTS.datagen_max_iter,
        instances=InstanceSamplerConfig(tasks=tuple(args.task or ())), label=args.label,
        tol=DEFAULTS.rho_star_tol if args.tol is None else args.tol, parent=args.parent,
        gradients=args.gradients, cone=cone_of(args) if needs_cone(args.label) else None,
    )  # fmt: skip
    workers = args.workers or max(1, os.cpu_count() or 1)
    manifest = generate(cfg, args.out, workers, args.backend, args.address, progress=not args.quiet)
    counts = manifest["counts"]
    print(
        f"\n{manifest['robot']} · {args.source} · {counts['rows']} rows in {len(manifest['shards'])} shards"
    )
    rows = [("SUF " + k, v) for k, v in sorted(counts["suf_status"].items())]
    rows += [("ρ* " + k, v) for k, v in sorted(counts["true_suf_status"].items())]
    rows += [("cone volume " + k, v) for k, v in sorted(counts.get("cone_status", {}).items())]
    rows += [("plan " + k, v) for k, v in sorted(counts["plan_status"].items())]
    rows += [("sampler rejected: " + k, v) for k, v in sorted(counts["sampler_rejections"].items())]
    print(markdown_table(("count", "n"), rows))
    print(f"\nwritten: {args.out}/manifest.json and shards")
    return 0


def cone_of(args: argparse.Namespace):
    """The force cone of ``--cone-axis``, ``--cone-angle`` and ``--cone-faces``."""
    from trajopt.metrics.cone_volume import ForceCone

    given = {k: getattr(args, k) for k in CONE_DEFAULTS}
    value = {k: default if given[k] is None else given[k] for k, default in CONE_DEFAULTS.items()}
    return ForceCone(tuple(value["cone_axis"]), value["cone_angle"], value["cone_faces"])


CONE_DEFAULTS = {"cone_axis": [1.0, 0.0, 0.0], "cone_angle": 30.0, "cone_faces": 32}
"""What ``--cone-*`` mean when not given (their parser default is None: not given)."""


def add_cone_arguments(p) -> None:
    """``--cone-axis X Y Z``, ``--cone-angle DEG``, ``--cone-faces N`` (defaults: :data:`CONE_DEFAULTS`)."""
    p.add_argument("--cone-axis", type=finite_float, nargs=3, default=None, metavar=("X", "Y", "Z"),
                   help="label cone: axis of the expected push (world frame; default 1 0 0)")  # fmt: skip
    p.add_argument("--cone-angle", type=bounded_float(0.0, 90.0, strict=True, high_strict=True), default=None,
                   help="label cone: half-angle [deg] in (0, 90) (default 30)")  # fmt: skip
    p.add_argument("--cone-faces", type=bounded_int(MIN_FACES, MAX_FACES), default=None,
                   help="label cone: faces of the polyhedral cone (default 32)")  # fmt: skip


def register(sub, bench_sub) -> None:
    """Add ``suf datagen``."""
    p = sub.add_parser("datagen", help="generate a dataset of exact SUF labels (Parquet + manifest)")
    p.add_argument("--robot", default=DEFAULT_ROBOT, help=ROBOT_HELP)
    p.add_argument("--source", choices=("stances", "plans", "dataset"), default="stances",
                   help="dataset: re-label the rows of the dataset --from")  # fmt: skip
    p.add_argument("--from", dest="parent", help="dataset source: the dataset folder to re-label")
    p.add_argument("--samples", type=bounded_int(1, MAX_SAMPLES), default=None,
                   help="stances, or task instances for plans (required with --source stances or plans; "
                   "not with --source dataset)")  # fmt: skip
    p.add_argument("--label", choices=LABELS, default="affine",
                   help="SUF labels: affine (DESIGN §3.1), true ρ* bounds (§3.2), both, cone (affine and "
                   "vol(P′ ∩ C), §4.1, fixed base), best (affine and ρ_best, §3.5)")  # fmt: skip
    add_cone_arguments(p)
    p.add_argument(
        "--tol",
        type=positive_float,
        default=None,
        help=f"ρ* (--label true or both): certified gap upper − lower [N] (default {DEFAULTS.rho_star_tol})",
    )
    p.add_argument(
        "--seed",
        type=seed_int,
        default=0,
        help="dataset seed (with the shard index, it names every row)",
    )
    p.add_argument(
        "--shard-size",
        type=bounded_int(0, max(MAX_SHARD_SIZE.values())),
        default=0,
        help=f"work units per shard (0: {DEFAULT_SHARD_SIZE['stances']} stances, "
        f"{DEFAULT_SHARD_SIZE['plans']} task instances; at most {MAX_SHARD_SIZE['stances']} stances, "
        f"{MAX_SHARD_SIZE['plans']} task instances, and {MAX_SHARDS} shards)",
    )
    p.add_argument("--objective", nargs="+", default=None, choices=objective_names(),
                   help=f"plans: solutions to label (default {' '.join(DATAGEN_OBJECTIVES)})")  # fmt: skip
    p.add_argument("--checkpoint", help="plans with suf-surrogate: the surrogate that plans")
    p.add_argument(
        "--gradients", type=bounded_int(0, MAX_GRADIENTS), default=0,
        help="directional derivatives of the affine SUF per row (envelope theorem; DESIGN §7)",
    )  # fmt: skip
    p.add_argument("--task", action="append", help="plans: task to draw instances of (repeatable)")
    p.add_argument(
        "--max-iter",
        type=bounded_int(1, MAX_ITER),
        default=None,
        help=f"plans: IPOPT iteration limit per solve (default {DEFAULTS.datagen_max_iter})",
    )
    p.add_argument("--workers", type=bounded_int(0, MAX_WORKERS), default=0,
                   help="parallel worker processes (0: all cores)")  # fmt: skip
    p.add_argument(
        "--backend",
        choices=("process", "ray"),
        default="process",
        help="where shards run: local processes or a Ray cluster",
    )
    p.add_argument("--address", help="ray: cluster address (default: start a local one)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--out", required=True, help="dataset folder (created; re-run to resume)")
    p.set_defaults(func=cmd_datagen, outputs={"out": "folder"})
