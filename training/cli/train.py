"""``suf train``: train a SUF surrogate on dataset folders into a self-describing checkpoint."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from surrogate.checkpoint import PLANNING_MAX
from surrogate.errors import InvalidConfig, SolverFailed
from surrogate.network.arrays import ACTIVATIONS, MLPConfig
from training.cli.common import bounded_float, bounded_int, nonnegative_float, seed_int
from training.cli.threads import add_threads_argument
from training.learning.config import (
    FIT_DEFAULTS,
    MAX_BATCH,
    MAX_EPOCHS,
    MAX_LAYERS,
    MAX_LR,
    MAX_MEMBERS,
    MAX_WIDTH,
    check_network,
)
from trajopt.measures import PRIMARY, target_names
from trajopt.reports.tables import markdown_table

MLP_DEFAULTS = MLPConfig(in_dim=1)
"""Architecture defaults (``in_dim`` is set from the data)."""


def cmd_train(args: argparse.Namespace) -> int:
    """Train a surrogate and print its test metrics (exit 3 if training diverged)."""
    from surrogate.checkpoint import check_planning
    from surrogate.files import check_replaceable
    from surrogate.manifest import is_checkpoint_folder
    from training.learning.config import FitConfig
    from training.learning.data import check_dataset_folders
    from training.learning.train import check_device, train_surrogate

    # every refusal before the data loads: --out, --data, the network's size, the planner, the device
    kept = [flag for flag, value in (("--hidden", args.hidden), ("--activation", args.activation)) if value]
    if args.init is not None and kept:
        raise InvalidConfig(f"{kept[0]} does not apply with --init: fine-tuning keeps {args.init}'s "
                            "architecture")  # fmt: skip
    args.hidden = args.hidden or list(MLP_DEFAULTS.hidden)
    check_replaceable(Path(args.out), "checkpoint", is_checkpoint_folder, args.overwrite)
    check_dataset_folders(args.data)
    check_network(tuple(args.hidden), args.members)
    planning = {"kappa": args.kappa, "trust_weight": args.trust_weight}
    check_planning(planning, args.members)
    device = args.device
    if device == "auto":
        import torch

        device = "cuda" if torch.cuda.is_available() else "cpu"
    check_device(device)
    cfg = FitConfig(epochs=args.epochs, batch=args.batch, lr=args.lr, patience=args.patience,
                    seed=args.seed, device=device, sobolev=args.sobolev)  # fmt: skip
    try:
        _, meta = train_surrogate(args.data, args.out, tuple(args.hidden), args.activation, cfg, args.seed,
                                  args.init, progress=not args.quiet, target=args.target,
                                  members=args.members, plan_weight=args.plan_weight, concave=args.concave,
                                  planning=planning, overwrite=args.overwrite)  # fmt: skip
    except SolverFailed as exc:  # training ran and diverged: exit 3, as a failed solve
        print(f"error: {exc}", file=sys.stderr)
        return 3
    m = meta.metrics["test"]
    print(
        f"\n{meta.robot} surrogate of the {meta.target} SUF, {meta.training['rows']} rows, device {device}\n"
    )
    rows = [
        (
            "all",
            m["rows"],
            m["mae"],
            m["rmse"],
            m["max_error"],
            m["r2"],
            f"{100 * m['rmse_over_range']:.2f} %",
        )
    ]
    for name, part in meta.metrics["test by source"].items():
        rows.append((name, part["rows"], part["mae"], part["rmse"], part["max_error"], part["r2"],
                     f"{100 * part['rmse_over_range']:.2f} %"))  # fmt: skip
    print(markdown_table(("test split", "rows", "MAE [N]", "RMSE [N]", "max [N]", "R²", "RMSE/range"), rows))
    print(f"\nwritten: {args.out}/model.pt, card.md, parity.png, tensorboard/ (losses per epoch)")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"metrics": meta.metrics, "training": meta.training}, fh, indent=2)
    return 0


def register(sub, bench_sub) -> None:
    """Add ``suf train``."""
    p = sub.add_parser("train", help="train a SUF surrogate on dataset folders")
    p.add_argument("--data", nargs="+", required=True, help="dataset folders (one robot)")
    p.add_argument("--out", required=True, help="checkpoint folder, e.g. checkpoints/NAME")
    p.add_argument("--init", help="fine-tune this checkpoint (keeps its architecture and normalisation)")
    p.add_argument("--target", choices=target_names(), default=PRIMARY,
                   help="affine SUF rho, true SUF rho_true_lower (§3.2), cone_root (§4.1), "
                   "or rho_best (§3.5)")  # fmt: skip
    p.add_argument(
        "--hidden",
        type=bounded_int(1, MAX_WIDTH),
        nargs="+",
        default=None,
        help=f"width of each hidden layer (default {' '.join(map(str, MLP_DEFAULTS.hidden))}; at most "
        f"{MAX_LAYERS} layers; not with --init)",
    )
    p.add_argument(
        "--activation",
        choices=ACTIVATIONS,
        help=f"smooth activation of the hidden layers (default: {MLP_DEFAULTS.activation}, softplus with "
        "--concave)",
    )
    p.add_argument("--concave", action="store_true",
                   help="networks concave in the torques and forces by design (DESIGN §7.2)")  # fmt: skip
    p.add_argument("--epochs", type=bounded_int(1, MAX_EPOCHS), default=FIT_DEFAULTS.epochs,
                   help="most passes over the training split")  # fmt: skip
    p.add_argument("--batch", type=bounded_int(1, MAX_BATCH), default=FIT_DEFAULTS.batch,
                   help="mini-batch size")  # fmt: skip
    p.add_argument("--lr", type=bounded_float(0.0, MAX_LR, strict=True), default=FIT_DEFAULTS.lr,
                   help="AdamW learning rate")  # fmt: skip
    p.add_argument(
        "--patience",
        type=bounded_int(1, MAX_EPOCHS),
        default=FIT_DEFAULTS.patience,
        help="early stopping: epochs without improvement",
    )
    p.add_argument("--seed", type=seed_int, default=0, help="split and initialisation seed")
    p.add_argument("--sobolev", type=nonnegative_float, default=FIT_DEFAULTS.sobolev,
                   help="weight of the gradient-label loss (datasets made with --gradients)")  # fmt: skip
    p.add_argument("--members", type=bounded_int(1, MAX_MEMBERS), default=1,
                   help="ensemble size K (networks from seeds seed…seed+K−1; DESIGN §7)")  # fmt: skip
    p.add_argument("--plan-weight", type=bounded_float(0.0, None, strict=True), default=1.0,
                   help="loss weight of rows from optimised plans (stances weigh 1)")  # fmt: skip
    p.add_argument("--kappa", type=bounded_float(0.0, PLANNING_MAX), default=0.0,
                   help="planner default: cost = mean − kappa · spread of the ensemble")  # fmt: skip
    p.add_argument("--trust-weight", type=bounded_float(0.0, PLANNING_MAX), default=0.0,
                   help="planner default: β of the trust-region penalty β·max(0, d − r)² [N]")  # fmt: skip
    p.add_argument("--device", choices=("cpu", "cuda", "auto"), default="auto",
                   help="where to train; auto: cuda when torch sees a GPU, else cpu")  # fmt: skip
    p.add_argument("--json", help="also write the metrics here")
    p.add_argument("--overwrite", action="store_true",
                   help="replace a checkpoint in --out whole (never another kind of folder)")  # fmt: skip
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    add_threads_argument(p)
    p.set_defaults(func=cmd_train, outputs={"out": "folder", "json": "file"})
