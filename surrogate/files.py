"""Output folders: one writer at a time, and written whole or not at all.

Two guarantees every command that writes a folder relies on (DESIGN §8):

- :func:`exclusive` holds an exclusive lock on a folder for the whole of a run. A second
  writer is refused at once with one line; it never waits and never interleaves its files.
  The lock is a sibling file ``.NAME.suf-lock`` (an OS lock through ``filelock``), so that
  the folder itself can be replaced while it is held; the kernel releases it when the
  process dies, even by ``kill -9``.
- :func:`staged_folder` writes a folder into a temporary sibling and renames it into place
  only when the run completes. Ctrl-C or an error leaves the previous folder untouched
  and no half-written one. An existing folder is replaced whole (``overwrite``), and only
  if it holds the same kind of output: a dataset is never replaced by a plan.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path

from filelock import FileLock, Timeout

from surrogate.errors import InvalidConfig

LOCK_SUFFIX = ".suf-lock"


def lock_path(folder: str | Path) -> Path:
    """The lock file of ``folder``: ``.NAME.suf-lock`` beside it."""
    folder = Path(folder).absolute()
    return folder.parent / f".{folder.name}{LOCK_SUFFIX}"


@contextlib.contextmanager
def exclusive(folder: str | Path, what: str = "--out") -> Iterator[Path]:
    """Hold the exclusive write lock of ``folder``; :class:`InvalidConfig` at once if another run holds it.

    Re-entrant within a process: a run that holds it may take it again (a staged write at the end).
    """
    path = lock_path(folder)
    path.parent.mkdir(parents=True, exist_ok=True)
    lock = FileLock(path, timeout=0, is_singleton=True)  # re-entrant: one instance per path and process
    try:
        lock.acquire()
    except Timeout:
        raise InvalidConfig(
            f"{what} {folder} is being written by another suf process (it holds {path}); "
            "wait for it to finish or choose another folder"
        ) from None
    try:
        yield Path(folder)
    finally:
        lock.release()


def is_empty_folder(path: Path) -> bool:
    """``path`` does not exist, or is a folder with nothing in it but the lock files of its sub-folders."""
    if not path.exists():
        return True
    return path.is_dir() and all(is_lock_file(p) for p in path.iterdir())


def is_lock_file(path: Path) -> bool:
    """``path`` is the lock file of a folder beside it (``.NAME.suf-lock``)."""
    return path.name.startswith(".") and path.name.endswith(LOCK_SUFFIX)


def check_replaceable(
    out: Path, kind: str, is_kind: Callable[[Path], bool], overwrite: bool, what: str = "--out"
) -> None:
    """Refuse a non-empty ``out`` unless ``overwrite`` and it holds a ``kind`` (``is_kind(out)``)."""
    if out.exists() and not out.is_dir():
        raise InvalidConfig(f"{what} {out} exists and is not a folder")
    refuse_inside_output(out, what)
    if is_empty_folder(out):
        return
    if not is_kind(out):
        raise InvalidConfig(
            f"{what} {out} is not empty and does not hold a {kind}; refusing to replace it "
            "(choose a new or empty folder)"
        )
    if not overwrite:
        raise InvalidConfig(f"{what} {out} already holds a {kind}; pass --overwrite to replace it whole")


def _umask() -> int:
    """The process's umask (read by setting it, then restoring it)."""
    mask = os.umask(0)
    os.umask(mask)
    return mask


def temporary_sibling(path: Path) -> Path:
    """A new empty file beside ``path`` (same folder, so ``os.replace`` is atomic), same suffix."""
    path.absolute().parent.mkdir(parents=True, exist_ok=True)
    fd, name = tempfile.mkstemp(
        prefix=f".{path.name}.", suffix=f".part{path.suffix}", dir=path.absolute().parent
    )
    os.close(fd)
    return Path(name)


def commit_file(part: Path, path: Path) -> None:
    """Give ``part`` the umask's file mode (mkstemp's is 0600) and rename it onto ``path``."""
    part.chmod(0o666 & ~_umask())
    os.replace(part, path)


def write_atomic(path: str | Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary sibling: the file is whole or untouched."""
    path = Path(path)
    part = temporary_sibling(path)
    try:
        part.write_text(text)
        commit_file(part, path)
    finally:
        part.unlink(missing_ok=True)


OUTPUT_MARKERS = {
    "manifest.json": "a dataset or checkpoint",
    "summary.json": "a plan",
    "analysis.json": "an analysis",
    "run.json": "a run of suf rl train",
    "eval.json": "an evaluation of suf rl eval",
}
"""A file every command's output folder holds (a dataset its manifest, a plan its summary), and what it is."""


def inside_output(out: Path, markers: tuple[str, ...] = tuple(OUTPUT_MARKERS)) -> Path | None:
    """The nearest folder above ``out`` holding an output (a file named in ``markers``), else None."""
    for parent in Path(out).absolute().parents:
        if any((parent / name).is_file() for name in markers):
            return parent
    return None


def refuse_inside_output(out: str | Path, what: str = "--out") -> None:
    """Refuse (one line) an ``out`` inside a folder that holds any command's output."""
    holder = inside_output(Path(out))
    if holder is None:
        return
    kinds = sorted({kind for name, kind in OUTPUT_MARKERS.items() if (holder / name).is_file()})
    raise InvalidConfig(f"{what} {out} is inside {holder}, which holds {' and '.join(kinds)}; "
                        "choose a folder outside it")  # fmt: skip


def replace_folder(new: Path, out: Path) -> None:
    """Put the finished folder ``new`` at ``out``, replacing whatever was there whole."""
    if not out.exists():
        os.replace(new, out)
        return
    old = Path(tempfile.mkdtemp(prefix=f".{out.name}.old-", dir=out.parent))
    os.replace(out, old / out.name)
    os.replace(new, out)
    shutil.rmtree(old, ignore_errors=True)


def remove_leftovers(out: Path) -> None:
    """Delete the staging and old copies of ``out`` that a killed run left beside it (call under its lock).

    While the lock is held no other run writes ``out``, so every such sibling is a dead run's.
    """
    parent = out.absolute().parent
    for pattern in (f".{out.name}.staging-*", f".{out.name}.old-*"):
        for leftover in parent.glob(pattern):
            shutil.rmtree(leftover, ignore_errors=True)


@contextlib.contextmanager
def staged_folder(
    out: str | Path,
    kind: str,
    is_kind: Callable[[Path], bool],
    overwrite: bool = False,
    what: str = "--out",
) -> Iterator[Path]:
    """Yield an empty temporary sibling of ``out``; on success it becomes ``out``, on any exception it goes.

    Holds ``out``'s lock throughout. ``kind`` names what the folder holds (in messages);
    ``is_kind`` recognises a folder of that kind, the only kind ``overwrite`` may replace.
    """
    out = Path(out)
    with exclusive(out, what):
        check_replaceable(out, kind, is_kind, overwrite, what)
        out.absolute().parent.mkdir(parents=True, exist_ok=True)
        remove_leftovers(out)
        staging = Path(tempfile.mkdtemp(prefix=f".{out.name}.staging-", dir=out.absolute().parent))
        staging.chmod(0o777 & ~_umask())  # mkdtemp's 0700 would outlive the rename
        try:
            yield staging
            replace_folder(staging, out)
        finally:
            shutil.rmtree(staging, ignore_errors=True)
