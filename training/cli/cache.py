"""``suf cache``: the compiled knot functions on disk (DESIGN §4.3), and the options of every command.

``--cache DIR`` and ``--knot-evaluation`` set ``$SUF_CACHE_DIR`` and ``$SUF_KNOT_EVALUATION``
for the command, so that its worker processes see them too.
"""

from __future__ import annotations

import argparse
import os

from trajopt.reports.tables import markdown_table
from trajopt.transcription.knots.cache import CACHE_ENV, FunctionCache, default_cache_dir, find_compiler
from trajopt.transcription.knots.store import EVALUATION_ENV, EVALUATIONS


def add_knot_options(parser: argparse.ArgumentParser) -> None:
    """``--cache`` and ``--knot-evaluation`` on ``parser`` and every sub-command under it."""
    parser.add_argument("--cache", default=argparse.SUPPRESS, metavar="DIR",
                        help=f"folder of the compiled knot functions (default: ${CACHE_ENV}, else "
                             "~/.cache/robust-suf/knot-functions)")  # fmt: skip
    parser.add_argument("--knot-evaluation", choices=EVALUATIONS, default=argparse.SUPPRESS,
                        help=f"how IPOPT evaluates the per-knot functions (default: ${EVALUATION_ENV}, else "
                             "compiled)")  # fmt: skip
    for action in parser._subparsers._group_actions if parser._subparsers else ():
        for child in getattr(action, "choices", {}).values():
            add_knot_options(child)


def apply_knot_options(args: argparse.Namespace) -> None:
    """Export the options to the environment of this process and its children."""
    if getattr(args, "cache", None):
        os.environ[CACHE_ENV] = str(args.cache)
    if getattr(args, "knot_evaluation", None):
        os.environ[EVALUATION_ENV] = args.knot_evaluation


def _cache() -> FunctionCache:
    return FunctionCache(default_cache_dir(), find_compiler() or "cc")


def cmd_cache_clear(args: argparse.Namespace) -> int:
    """Delete every compiled knot function of the cache folder."""
    cache = _cache()
    removed = cache.clear()
    print(f"removed {removed} compiled knot functions from {cache.folder}")
    return 0


def cmd_cache_info(args: argparse.Namespace) -> int:
    """The cache folder, the compiler, and each compiled function with its size."""
    cache = _cache()
    print(f"cache: {cache.folder}\ncompiler: {find_compiler() or 'none found (virtual machine)'}")
    rows = [(p.stem, f"{p.stat().st_size / 1e6:.1f}") for p in cache.entries() if p.suffix == ".so"]
    print(markdown_table(("knot function", "MB"), rows) if rows else "no compiled knot functions")
    return 0


def register(sub, bench_sub) -> None:
    """Add ``suf cache clear`` and ``suf cache info``."""
    p = sub.add_parser("cache", help="the compiled knot functions on disk")
    cache_sub = p.add_subparsers(dest="cache_command", required=True)
    cache_sub.add_parser("clear", help="delete every compiled knot function").set_defaults(
        func=cmd_cache_clear
    )
    cache_sub.add_parser("info", help="list the compiled knot functions").set_defaults(func=cmd_cache_info)
