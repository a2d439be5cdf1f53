"""The one writer of a benchmark's report: its Markdown, its JSON and its figures, beside each other.

Every file goes through :func:`surrogate.files.write_atomic` (whole or untouched); whether an
existing file may be replaced is decided before the benchmark runs
(:func:`training.cli.outputs.guarded`, ``--overwrite``).
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Callable, Mapping
from pathlib import Path

from bench.machine import run_line
from surrogate.files import write_atomic


def _plain(value):
    """JSON for what ``json`` cannot write: a dataclass as its fields, anything else as a float."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return dataclasses.asdict(value)
    return float(value)


def write_report(
    out: str | Path,
    title: str | None,
    body: str,
    data=None,
    figures: Mapping[str, Callable[[Path], object]] | None = None,
    stamp: bool = False,
) -> str:
    """Write ``out`` (Markdown), ``out.json`` (``data``) and each figure; returns the Markdown written.

    The Markdown is ``# title``, a blank line and ``body`` (``body`` alone when ``title`` is None,
    as when the body holds its own heading), then the run line when ``stamp``. ``data`` None writes
    no JSON. ``figures`` maps a suffix (``.png``) to a function that draws into the path it is given.
    """
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    text = (f"# {title}\n\n" if title is not None else "") + body + (run_line() if stamp else "")
    write_atomic(out, text)
    if data is not None:
        write_atomic(out.with_suffix(".json"), json.dumps(data, indent=2, default=_plain) + "\n")
    for suffix, draw in (figures or {}).items():
        draw(out.with_suffix(suffix))
    return text
