"""The ``suf`` program: every layer's sub-commands under one parser.

It lives here, at the top of the dependency chain (trajopt ← datagen ← training), so
that no lower layer imports a higher one. Package errors print one ``error:`` line and
exit with status 2.
"""

from __future__ import annotations

import argparse
import os
import sys

from datagen.storage import CorruptDataset
from surrogate.checkpoint import CheckpointError
from trajopt import cli as trajopt_cli
from trajopt.errors import SufError


def build_parser() -> argparse.ArgumentParser:
    """Argument parser of the ``suf`` command."""
    from datagen import cli as datagen_cli
    from training import commands as training_cli
    from training.rl import commands as rl_cli

    parser = argparse.ArgumentParser(prog="suf", description="Smallest unrejectable force tools.")
    sub = parser.add_subparsers(dest="command", required=True)
    bench = sub.add_parser("bench", help="benchmarks that write Markdown tables")
    bench_sub = bench.add_subparsers(dest="bench", required=True)
    trajopt_cli.register(sub, bench_sub)
    datagen_cli.register(sub, bench_sub)
    training_cli.register(sub, bench_sub)
    rl_cli.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``suf``."""
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except (SufError, CheckpointError, CorruptDataset) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
