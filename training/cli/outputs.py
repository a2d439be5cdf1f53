"""``--out FILE`` of the commands that write one file (benchmarks, ``suf rl bench``), and its guard."""

from __future__ import annotations

import functools
from collections.abc import Callable, Iterable

from bench.files import outputs_of, refuse_existing
from surrogate.files import refuse_inside_output
from training.cli.common import writable_file


def add_out_file(parser, default: str | None, help: str) -> None:
    """Add ``--out FILE`` and ``--overwrite`` (replace existing output files) to a benchmark parser."""
    parser.add_argument("--out", default=default, help=help)
    parser.add_argument("--overwrite", action="store_true", help="replace the output files if they exist")


def guarded(
    func: Callable, suffixes: Iterable[str] = (".json",), default: Callable | None = None
) -> Callable:
    """``func`` after refusing an existing ``--out`` (and its ``suffixes`` siblings) unless ``--overwrite``.

    ``default(args)`` gives ``--out`` when it was not passed (a name that depends on the robot).
    """
    suffixes = tuple(suffixes)

    @functools.wraps(func)
    def run(args):
        if args.out is None and default is not None:
            args.out = default(args)
            writable_file(args.out, "--out")
        refuse_inside_output(args.out)
        refuse_existing(outputs_of(args.out, suffixes), args.overwrite)
        return func(args)

    return run
