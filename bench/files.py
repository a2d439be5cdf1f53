"""Benchmark output files: never an existing file replaced unasked, never one half written."""

from __future__ import annotations

import functools
import os
import tempfile
from collections.abc import Callable, Iterable
from pathlib import Path

from surrogate.errors import InvalidConfig
from trajopt.reports.figures import FIGURE_FORMATS, figure_path, figure_suffix


def _temporary_sibling(path: Path) -> Path:
    """A new empty file beside ``path`` (same folder, so ``os.replace`` is atomic), same suffix."""
    path.absolute().parent.mkdir(parents=True, exist_ok=True)
    fd, name = tempfile.mkstemp(
        prefix=f".{path.name}.", suffix=f".part{path.suffix}", dir=path.absolute().parent
    )
    os.close(fd)
    return Path(name)


def _commit(part: Path, path: Path) -> None:
    """Give ``part`` the umask's file mode (mkstemp's is 0600) and rename it onto ``path``."""
    mask = os.umask(0)
    os.umask(mask)
    part.chmod(0o666 & ~mask)
    os.replace(part, path)


def write_atomic(path: str | Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary sibling: the file is whole or untouched."""
    path = Path(path)
    part = _temporary_sibling(path)
    try:
        part.write_text(text)
        _commit(part, path)
    finally:
        part.unlink(missing_ok=True)


def save_figure(fig, path: str | Path, **kwargs) -> None:
    """``fig.savefig(path)`` through a temporary sibling, in this run's figure format.

    A ``.png``/``.pdf``/``.svg`` path takes the suffix of the run's format
    (:func:`~trajopt.reports.figures.figure_format_of_run`, ``png`` by default).
    """
    path = figure_path(path) if Path(path).suffix.lstrip(".") in FIGURE_FORMATS else Path(path)
    part = _temporary_sibling(path)
    try:
        fig.savefig(part, format=path.suffix.lstrip(".") or None, **kwargs)
        _commit(part, path)
    finally:
        part.unlink(missing_ok=True)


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
    from surrogate.files import refuse_inside_output
    from training.cli.common import writable_file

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
