"""The training layer's commands: ``suf train`` and ``suf bench compare``."""

from __future__ import annotations

import argparse
import json

from trajopt.report import markdown_table


def cmd_train(args: argparse.Namespace) -> int:
    """Train a surrogate and print its test metrics."""
    from training.fit import FitConfig
    from training.train import train_surrogate

    device = args.device
    if device == "auto":
        import torch

        device = "cuda" if torch.cuda.is_available() else "cpu"
    cfg = FitConfig(epochs=args.epochs, batch=args.batch, lr=args.lr, patience=args.patience,
                    seed=args.seed, device=device)  # fmt: skip
    _, meta = train_surrogate(args.data, args.out, tuple(args.hidden), args.activation, cfg, args.seed,
                              args.init, progress=not args.quiet, target=args.target)  # fmt: skip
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


def cmd_bench_compare(args: argparse.Namespace) -> int:
    """Run the comparison and write bench/compare.md and .json."""
    from pathlib import Path

    from training.compare import CompareConfig, run_compare, tables, write_compare

    cfg = CompareConfig(instances=args.instances, knots=args.knots)
    if args.robot:
        cfg.tasks = {r: cfg.tasks[r] for r in args.robot}
    if args.task:
        cfg.tasks = {r: tuple(args.task) for r in cfg.tasks}
    for spec in args.checkpoint or []:
        robot, _, path = spec.partition("=")
        cfg.checkpoints[robot] = path
    for spec in args.true_checkpoint or []:
        robot, _, path = spec.partition("=")
        cfg.true_checkpoints[robot] = path
    if args.no_true:
        cfg.true_checkpoints = {}
    result = run_compare(cfg, progress=not args.quiet)
    write_compare(result, Path(args.out))
    print(tables(result))
    print(f"written: {args.out} and {Path(args.out).with_suffix('.json')}")
    return 0


def cmd_bench_rounds(args: argparse.Namespace) -> int:
    """Summarise exploitation-gap rounds and write a Markdown table."""
    from pathlib import Path

    from training.rounds import rounds_table

    text = rounds_table(args.data, args.target)
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text("# Exploitation gap by round (`suf bench rounds`)\n\n" + text + "\n")
    print(text)
    print(f"\nwritten: {args.out}")
    return 0


def register(sub, bench_sub) -> None:
    """Add this layer's sub-commands."""
    p = sub.add_parser("train", help="train a SUF surrogate on dataset folders")
    p.add_argument("--data", nargs="+", required=True, help="dataset folders (one robot)")
    p.add_argument("--out", required=True, help="checkpoint folder, e.g. checkpoints/NAME")
    p.add_argument("--init", help="fine-tune this checkpoint (keeps its architecture and normalisation)")
    p.add_argument("--target", choices=("affine", "true"), default="affine",
                   help="label to learn: affine SUF rho, or true SUF rho_true_lower (SPEC §3.2)")  # fmt: skip
    p.add_argument("--hidden", type=int, nargs="+", default=[128, 128, 128])
    p.add_argument("--activation", default="silu", choices=("silu", "tanh", "softplus"))
    p.add_argument("--epochs", type=int, default=400)
    p.add_argument("--batch", type=int, default=256)
    p.add_argument("--lr", type=float, default=2e-3)
    p.add_argument("--patience", type=int, default=40, help="early stopping: epochs without improvement")
    p.add_argument("--seed", type=int, default=0, help="split and initialisation seed")
    p.add_argument("--device", default="auto", help="cpu, cuda, or auto")
    p.add_argument("--json", help="also write the metrics here")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=cmd_train)

    p = bench_sub.add_parser(
        "compare", help="surrogate planner vs exact bilevel formulation (held-out tasks)"
    )
    p.add_argument("--robot", action="append", choices=("anymal_kinova", "panda"), help="default: both")
    p.add_argument("--task", action="append", help="override the tasks (default: SPEC §5 set per robot)")
    p.add_argument("--checkpoint", action="append", help="ROBOT=PATH (default: checkpoints/ROBOT)")
    p.add_argument("--true-checkpoint", action="append",
                   help="ROBOT=PATH of the ρ* surrogate (default: checkpoints/ROBOT-true)")  # fmt: skip
    p.add_argument("--no-true", action="store_true", help="skip the suf-surrogate-true objective")
    p.add_argument("--instances", type=int, default=3, help="held-out instances per task")
    p.add_argument("--knots", type=int, default=21)
    p.add_argument("--out", default="bench/compare.md")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=cmd_bench_compare)

    p = bench_sub.add_parser("rounds", help="exploitation gap of suf-surrogate plan datasets, one per round")
    p.add_argument("--data", nargs="+", required=True, help="datasets of suf-surrogate plans, in round order")
    p.add_argument("--target", choices=("affine", "true"), default="affine",
                   help="the label the planning checkpoints learned (the error is against it)")  # fmt: skip
    p.add_argument("--out", default="bench/rounds.md")
    p.set_defaults(func=cmd_bench_rounds)
