"""Output folders of every ``suf`` command, recognised by a marker file: none is written inside another."""

from __future__ import annotations

from pathlib import Path

from surrogate.errors import InvalidConfig
from surrogate.files import inside_output

OUTPUT_MARKERS = {
    "manifest.json": "a dataset or checkpoint",
    "summary.json": "a plan",
    "analysis.json": "an analysis",
    "run.json": "a run of suf rl train",
    "eval.json": "an evaluation of suf rl eval",
}
"""A file every such output holds (a plan its summary, a run its record), and what that output is."""


def refuse_inside_output(out: str | Path, what: str = "--out") -> None:
    """Refuse (one line) an ``out`` inside a folder that holds any command's output."""
    holder = inside_output(Path(out), tuple(OUTPUT_MARKERS))
    if holder is None:
        return
    kinds = sorted({kind for name, kind in OUTPUT_MARKERS.items() if (holder / name).is_file()})
    raise InvalidConfig(f"{what} {out} is inside {holder}, which holds {' and '.join(kinds)}; "
                        "choose a folder outside it")  # fmt: skip
