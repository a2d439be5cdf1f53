"""The ``suf`` program: one parser, each command group registered by its own module.

It lives at the top of the dependency chain (surrogate ← trajopt ← datagen ← training),
so that no lower layer imports a higher one. Every error the package raises on purpose is
a :class:`~surrogate.errors.SufError`: it prints one ``error:`` line and exits with status 2.
Commands import their heavy dependencies (torch, gymnasium) only when they run.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from surrogate.errors import InvalidConfig, SufError
from surrogate.files import refuse_inside_output
from training.cli import analyze, bench, cache, datagen, info, learn, plan, rl, robots, suf, train
from training.cli.common import writable_file, writable_folder
from training.cli.interrupt import INTERRUPTED
from training.cli.threads import limit_threads, stop_progress_monitor
from trajopt import __version__

DESCRIPTION = (
    "Smallest unrejectable force (SUF) tools: the exact SUF of a state, datasets of it, "
    "a learned SUF cost, and trajectory planning with that cost, judged by the exact SUF."
)

GROUPS = (robots, suf, plan, analyze, datagen, train, learn, bench, rl, info, cache)


class SufHelpFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """Help that adds ``(default: VALUE)`` once, and only where it says something.

    Nothing is added to a required option, to a flag, to an option whose default is ``None``
    (unset), or to a help text that already names its default.
    """

    def _get_help_string(self, action: argparse.Action) -> str:
        """The help text, with the default appended where it is informative and not yet stated."""
        text = action.help or ""
        flag = action.nargs == 0  # --overwrite, --quiet: present or not
        if action.required or flag or action.default is None or "default" in text:
            return text
        return super()._get_help_string(action)


class SufParser(argparse.ArgumentParser):
    """An argument parser whose errors are one ``error:`` line (exit 2), like every package error.

    Help shows an option's default once (:class:`SufHelpFormatter`), and marks required options.
    """

    def __init__(self, *args, **kwargs):
        kwargs.setdefault("formatter_class", SufHelpFormatter)
        super().__init__(*args, **kwargs)

    def add_argument(self, *args, **kwargs):
        """``add_argument``, with ``(required)`` added to the help of a required option."""
        if kwargs.get("required") and kwargs.get("help"):
            kwargs["help"] += " (required)"
        return super().add_argument(*args, **kwargs)

    def error(self, message: str):
        """Print ``error: PROG: MESSAGE`` and exit 2 (no usage block)."""
        self.exit(2, f"error: {self.prog}: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    """Argument parser of the ``suf`` command."""
    parser = SufParser(prog="suf", description=DESCRIPTION)
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    bench_parser = sub.add_parser("bench", help="benchmarks that write Markdown tables")
    bench_sub = bench_parser.add_subparsers(dest="bench", required=True)
    for group in GROUPS:
        group.register(sub, bench_sub)
    cache.add_knot_options(parser)
    return parser


def check_outputs(args: argparse.Namespace) -> None:
    """Every output a command declared (``outputs``) can be written: checked before any work."""
    for name, kind in getattr(args, "outputs", {}).items():
        value = getattr(args, name, None)
        if not value:
            continue
        what = "--" + name.replace("_", "-")
        if kind == "folder":
            writable_folder(value, what)
        elif value != "-":  # a file: never inside another output, never replacing one unasked
            writable_file(value, what)
            refuse_inside_output(value, what)
            if Path(value).exists() and not getattr(args, "overwrite", False):
                raise InvalidConfig(f"{what} {value} already exists; pass --overwrite to replace it, or "
                                    "choose a new file name")  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``suf``: exit 0 on success, 2 on a package error, 130 on Ctrl-C."""
    try:
        args = build_parser().parse_args(argv)
    except SystemExit as exc:  # --help (0) or a parse error, already printed as one line (2)
        return int(exc.code or 0)
    limit_threads(getattr(args, "threads", 1))
    cache.apply_knot_options(args)
    stop_progress_monitor()
    try:
        check_outputs(args)
        return args.func(args)
    except SufError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(INTERRUPTED, file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
