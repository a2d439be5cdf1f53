"""Benchmark output files: never an existing file replaced unasked, never one half written."""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

from surrogate.errors import InvalidConfig
from trajopt.reports.figures import figure_suffix


def outputs_of(out: str | Path, suffixes: Iterable[str]) -> list[Path]:
    """The files a benchmark writes: ``out`` and ``out`` with each of ``suffixes`` (``.json``, ``.png``).

    ``.png`` stands for this run's figure format (:func:`~trajopt.reports.figures.figure_suffix`).
    """
    out = Path(out)
    suffixes = [figure_suffix() if s == ".png" else s for s in suffixes]
    return [out] + [out.with_suffix(s) for s in suffixes if out.with_suffix(s) != out]


def refuse_existing(paths: Iterable[Path], overwrite: bool, what: str = "--out") -> None:
    """Refuse (one line) to replace any existing file of ``paths`` unless ``overwrite``; never a folder."""
    for path in paths:
        if path.is_dir():
            raise InvalidConfig(f"{what}: {path} is a folder; give a file name")
    held = [str(p) for p in paths if p.exists() or p.is_symlink()]
    if held and not overwrite:
        raise InvalidConfig(f"{what}: {', '.join(held)} already exist(s); pass --overwrite to replace, "
                            "or choose another file name")  # fmt: skip
