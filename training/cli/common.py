"""What several command groups share: help strings and checks that outputs can be written."""

from __future__ import annotations

import argparse
import math
import tempfile
from pathlib import Path

from surrogate.errors import InvalidConfig
from trajopt.model.robots import DEFAULT_ROBOT, REGISTERED

ROBOT_HELP = f"registered name ({', '.join(REGISTERED)}) or path to a robot spec .toml"

__all__ = [
    "DEFAULT_ROBOT",
    "ROBOT_HELP",
    "SEED_MAX",
    "add_figure_format",
    "add_format_option",
    "bounded_float",
    "bounded_int",
    "finite_float",
    "ipopt_print_level",
    "seed_int",
    "knot_count",
    "nonnegative_float",
    "nonnegative_int",
    "positive_float",
    "positive_int",
    "writable_file",
    "writable_folder",
]


def _probe(folder: Path, what: str) -> None:
    """Create and remove a temporary file in ``folder``: the only test that also holds for root."""
    try:
        with tempfile.NamedTemporaryFile(dir=folder, prefix=".suf-probe-"):
            pass
    except OSError as exc:
        raise InvalidConfig(f"{what}: cannot write into {folder} ({exc.strerror})") from exc


def writable_folder(path: str | Path, what: str = "--out") -> Path:
    """``path`` is, or can become, a writable folder; checked before any work, creating nothing."""
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise InvalidConfig(f"{what} {p} exists and is not a folder")
    existing = p
    while not existing.exists():
        existing = existing.parent
    if not existing.is_dir():
        raise InvalidConfig(f"{what} {p}: {existing} is not a folder")
    _probe(existing, f"{what} {p}")
    return p


def writable_file(path: str | Path, what: str) -> Path:
    """``path`` is, or can become, a writable file (not a folder); checked before any work."""
    p = Path(path)
    if p.is_dir():
        raise InvalidConfig(f"{what} {p} is a folder; give a file name")
    writable_folder(p.parent if str(p.parent) else Path("."), what)
    return p


def _number(kind, low: float | None, strict: bool, high: float | None = None, high_strict: bool = False):
    """An argparse ``type`` accepting finite ``kind`` values above ``low`` (or at it, unless ``strict``).

    ``inf`` and ``nan`` are refused for every float; ``high`` bounds the value from above
    (inclusive, or exclusive with ``high_strict``), so that a size option is refused before anything
    is allocated.
    """
    show = str if kind is int else (lambda x: f"{x:g}")
    parts = [] if low is None else [f"> {show(low)}" if strict else f">= {show(low)}"]
    if high is not None:
        parts.append(f"< {show(high)}" if high_strict else f"<= {show(high)}")
    bound = " and ".join(parts) or "finite"

    def parse(text: str):
        try:
            value = kind(text)
        except (ValueError, OverflowError):
            kind_name = "an integer" if kind is int else "a number"
            raise argparse.ArgumentTypeError(f"{text!r} is not {kind_name}") from None
        if not math.isfinite(value):
            raise argparse.ArgumentTypeError(f"must be a finite number, got {text}")
        below = low is not None and not (value > low if strict else value >= low)
        above = high is not None and not (value < high if high_strict else value <= high)
        if below or above:
            raise argparse.ArgumentTypeError(f"must be {bound}, got {text}")
        return value

    parse.__name__ = f"{kind.__name__} {bound}"
    return parse


def bounded_int(low: int, high: int):
    """An argparse ``type``: an integer in ``[low, high]``."""
    return _number(int, low, strict=False, high=high)


def bounded_float(low: float | None, high: float | None, strict: bool = False, high_strict: bool = False):
    """An argparse ``type``: a finite float above ``low`` (``None``: no bound) and at most ``high``.

    ``strict`` / ``high_strict``: the bound itself is refused (an open interval at that end).
    """
    return _number(float, low, strict=strict, high=high, high_strict=high_strict)


SEED_MAX = 2**32 - 1
"""Largest seed: NumPy's ``SeedSequence``, torch and Parquet's int64 columns all hold it."""

INT_MAX = 2**31 - 1
"""Largest count of any option: IPOPT, Clarabel and torch read counts as 32-bit integers."""
KNOTS_MAX = 1001
"""Most knots of a plan: a mesh of 1,001 knots is 10× the finest the benchmarks use (81)."""

positive_int = _number(int, 0, strict=True, high=INT_MAX)
nonnegative_int = _number(int, 0, strict=False, high=INT_MAX)
positive_float = _number(float, 0.0, strict=True)
knot_count = _number(int, 3, strict=False, high=KNOTS_MAX)
nonnegative_float = _number(float, 0.0, strict=False)
finite_float = _number(float, None, strict=False)
seed_int = bounded_int(0, SEED_MAX)
ipopt_print_level = bounded_int(0, 12)


def add_format_option(parser: argparse.ArgumentParser) -> None:
    """``--format png|pdf|svg``: the file format of the figures the command writes."""
    from trajopt.reports.figures import FIGURE_FORMATS

    parser.add_argument("--format", choices=FIGURE_FORMATS, default="png",
                        help="file format of the figures")  # fmt: skip


def add_figure_format(subparsers, names) -> None:
    """Give the commands ``names`` of ``subparsers`` ``--format``; their figures are written in it.

    Each command's ``func`` then runs inside
    :func:`~trajopt.reports.figures.figure_format_of_run`, so the figures written deep inside
    a benchmark (``trajopt.reports.figures.save_figure``) take the format's suffix.
    """
    import functools

    from trajopt.reports.figures import figure_format_of_run

    for name in names:
        parser = subparsers.choices[name]
        add_format_option(parser)
        func = parser.get_default("func")

        @functools.wraps(func)
        def run(args, func=func):
            with figure_format_of_run(args.format):
                return func(args)

        parser.set_defaults(func=run)
