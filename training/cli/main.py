"""The ``suf`` program: one parser, each command group registered by its own module.

It lives at the top of the dependency chain (surrogate ← trajopt ← datagen ← training),
so that no lower layer imports a higher one. Every error the package raises on purpose is
a :class:`~surrogate.errors.SufError`: it prints one ``error:`` line and exits with status 2.
Commands import their heavy dependencies (torch, gymnasium) only when they run.
"""

from __future__ import annotations

import argparse
import os
import sys

from surrogate.errors import SufError
from training.cli import analyze, bench, datagen, plan, rl, robots, suf, train

GROUPS = (robots, suf, plan, analyze, datagen, train, bench, rl)


def build_parser() -> argparse.ArgumentParser:
    """Argument parser of the ``suf`` command."""
    parser = argparse.ArgumentParser(prog="suf", description="Smallest unrejectable force tools.")
    sub = parser.add_subparsers(dest="command", required=True)
    bench_parser = sub.add_parser("bench", help="benchmarks that write Markdown tables")
    bench_sub = bench_parser.add_subparsers(dest="bench", required=True)
    for group in GROUPS:
        group.register(sub, bench_sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``suf``."""
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except SufError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
