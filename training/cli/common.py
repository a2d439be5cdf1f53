"""What several command groups share: help strings and checks that outputs can be written."""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

from surrogate.errors import InvalidConfig
from trajopt.model.robots import DEFAULT_ROBOT, REGISTERED

ROBOT_HELP = f"registered name ({', '.join(REGISTERED)}) or path to a robot spec .toml"

__all__ = [
    "DEFAULT_ROBOT",
    "ROBOT_HELP",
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


def _number(kind, low: float, strict: bool):
    """An argparse ``type`` accepting ``kind`` values above ``low`` (or at it, unless ``strict``)."""
    bound = f"> {low:g}" if strict else f">= {low:g}"

    def parse(text: str):
        try:
            value = kind(text)
        except ValueError:
            kind_name = "an integer" if kind is int else "a number"
            raise argparse.ArgumentTypeError(f"{text!r} is not {kind_name}") from None
        if not (value > low if strict else value >= low) or value != value:
            raise argparse.ArgumentTypeError(f"must be {bound}, got {text}")
        return value

    parse.__name__ = f"{kind.__name__} {bound}"
    return parse


positive_int = _number(int, 0, strict=True)
nonnegative_int = _number(int, 0, strict=False)
positive_float = _number(float, 0.0, strict=True)
knot_count = _number(int, 3, strict=False)
nonnegative_float = _number(float, 0.0, strict=False)
