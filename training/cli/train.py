"""``suf train``: train a SUF surrogate on dataset folders into a self-describing checkpoint."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from surrogate.errors import InvalidConfig
from surrogate.network.arrays import ACTIVATIONS, MLPConfig
from training.cli.common import nonnegative_float, positive_float, positive_int, seed_int
from training.cli.threads import add_threads_argument
from training.config import FIT_DEFAULTS
from trajopt.reports.tables import markdown_table

MLP_DEFAULTS = MLPConfig(in_dim=1)
"""Architecture defaults (``in_dim`` is set from the data)."""


def cmd_train(args: argparse.Namespace) -> int:
    """Train a surrogate and print its test metrics."""
    from training.config import FitConfig
    from training.train import train_surrogate

    if (Path(args.out) / "model.pt").exists() and not args.overwrite:
        raise InvalidConfig(f"{args.out} already holds a checkpoint; pass --overwrite to replace it")
    device = args.device
    if device == "auto":
        import torch

        device = "cuda" if torch.cuda.is_available() else "cpu"
    cfg = FitConfig(epochs=args.epochs, batch=args.batch, lr=args.lr, patience=args.patience,
                    seed=args.seed, device=device, sobolev=args.sobolev)  # fmt: skip
    _, meta = train_surrogate(args.data, args.out, tuple(args.hidden), args.activation, cfg, args.seed,
                              args.init, progress=not args.quiet, target=args.target, members=args.members,
                              plan_weight=args.plan_weight, concave=args.concave,
                              planning={"kappa": args.kappa, "trust_weight": args.trust_weight})  # fmt: skip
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
    print(f"\nwritten: {args.out}/model.pt, card.md, parity.png")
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
    p.add_argument("--target", choices=("affine", "true", "cone", "best"), default="affine",
                   help="affine SUF rho, true SUF rho_true_lower (§3.2), cone_root (§4.1), "
                   "or rho_best (§3.5)")  # fmt: skip
    p.add_argument(
        "--hidden",
        type=positive_int,
        nargs="+",
        default=list(MLP_DEFAULTS.hidden),
        help="width of each hidden layer",
    )
    p.add_argument(
        "--activation",
        choices=ACTIVATIONS,
        help=f"smooth activation of the hidden layers (default: {MLP_DEFAULTS.activation}, softplus with "
        "--concave)",
    )
    p.add_argument("--concave", action="store_true",
                   help="networks concave in the torques and forces by design (DESIGN §7.2)")  # fmt: skip
    p.add_argument(
        "--epochs", type=positive_int, default=FIT_DEFAULTS.epochs, help="most passes over the training split"
    )
    p.add_argument("--batch", type=positive_int, default=FIT_DEFAULTS.batch, help="mini-batch size")
    p.add_argument("--lr", type=positive_float, default=FIT_DEFAULTS.lr, help="AdamW learning rate")
    p.add_argument(
        "--patience",
        type=positive_int,
        default=FIT_DEFAULTS.patience,
        help="early stopping: epochs without improvement",
    )
    p.add_argument("--seed", type=seed_int, default=0, help="split and initialisation seed")
    p.add_argument("--sobolev", type=nonnegative_float, default=FIT_DEFAULTS.sobolev,
                   help="weight of the gradient-label loss (datasets made with --gradients)")  # fmt: skip
    p.add_argument("--members", type=positive_int, default=1,
                   help="ensemble size K (networks from seeds seed…seed+K−1; DESIGN §7)")  # fmt: skip
    p.add_argument("--plan-weight", type=positive_float, default=1.0,
                   help="loss weight of rows from optimised plans (stances weigh 1)")  # fmt: skip
    p.add_argument("--kappa", type=nonnegative_float, default=0.0,
                   help="planner default: cost = mean − kappa · spread of the ensemble")  # fmt: skip
    p.add_argument("--trust-weight", type=nonnegative_float, default=0.0,
                   help="planner default: β of the trust-region penalty β·max(0, d − r)² [N]")  # fmt: skip
    p.add_argument("--device", default="auto", help="cpu, cuda, or auto")
    p.add_argument("--json", help="also write the metrics here")
    p.add_argument("--overwrite", action="store_true", help="replace a checkpoint already in --out")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    add_threads_argument(p)
    p.set_defaults(func=cmd_train, outputs={"out": "folder", "json": "file"})
