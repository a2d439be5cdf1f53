"""Content hashes and the manifests that hold them: one helper for datasets, checkpoints and RL runs.

Two manifest layouts exist on disk, and both are built from these helpers:

- a dataset's ``manifest.json`` lists its shards (``file``, ``rows``, ``sha256``; :mod:`datagen.storage`);
- a checkpoint's ``manifest.json`` (:data:`CHECKPOINT_MANIFEST`) maps each hashed file to its
  ``sha256`` and ``bytes`` (:func:`write_checkpoint_manifest`, :func:`verify_checkpoint_manifest`).

Every manifest is written atomically (:func:`atomic_write_bytes`): a reader sees the old file or the
new one, never half of one.
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Callable, Iterable
from pathlib import Path

from surrogate.errors import CheckpointError

MANIFEST = "manifest.json"
CHECKPOINT_MANIFEST = "robust-suf-checkpoint-manifest/1"
"""The ``format`` of a checkpoint's manifest."""


def sha256_file(path: str | Path) -> str:
    """Hex SHA-256 of a file, read in 1 MiB blocks."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def sha256_json(value) -> str:
    """Hex SHA-256 of ``value`` as JSON with sorted keys (a hash of a configuration)."""
    return hashlib.sha256(json.dumps(value, sort_keys=True).encode()).hexdigest()


def atomic_write_bytes(path: str | Path, writer: Callable) -> None:
    """Write ``path`` by ``writer(fh)`` into a hidden temporary sibling, flushed and renamed into place."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    try:
        with open(tmp, "wb") as fh:
            writer(fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def write_json(path: str | Path, value: dict) -> None:
    """Write ``value`` as indented JSON, atomically."""
    text = json.dumps(value, indent=2) + "\n"
    atomic_write_bytes(path, lambda fh: fh.write(text.encode()))


def write_checkpoint_manifest(folder: str | Path, names: Iterable[str]) -> Path:
    """Write ``folder/manifest.json``: the SHA-256 and size of every file in ``names``."""
    folder = Path(folder)
    files = {name: {"sha256": sha256_file(folder / name), "bytes": (folder / name).stat().st_size}
             for name in names}  # fmt: skip
    write_json(folder / MANIFEST, {"format": CHECKPOINT_MANIFEST, "files": files})
    return folder / MANIFEST


def is_checkpoint_folder(path: str | Path) -> bool:
    """``path`` is a folder with a checkpoint manifest (:data:`CHECKPOINT_MANIFEST`).

    The only kind of folder a checkpoint may replace (:func:`surrogate.files.staged_folder`).
    """
    try:
        manifest = json.loads((Path(path) / MANIFEST).read_text())
    except (OSError, ValueError):
        return False
    return isinstance(manifest, dict) and manifest.get("format") == CHECKPOINT_MANIFEST


def verify_checkpoint_manifest(folder: str | Path, names: Iterable[str]) -> None:
    """Raise :class:`CheckpointError` unless every file in ``names`` matches ``manifest.json``."""
    folder = Path(folder)
    path = folder / MANIFEST
    try:
        files = json.loads(path.read_text())["files"]
    except FileNotFoundError as exc:
        raise CheckpointError(
            f"{folder} has no {MANIFEST} with content hashes: it cannot be verified"
        ) from exc
    except (ValueError, KeyError, TypeError) as exc:
        raise CheckpointError(f"{path} is not a checkpoint manifest: {exc}") from exc
    for name in names:
        entry = files.get(name) if isinstance(files, dict) else None
        if not isinstance(entry, dict) or "sha256" not in entry:
            raise CheckpointError(f"{path} lists no SHA-256 for {name}")
        if sha256_file(folder / name) != entry["sha256"]:
            raise CheckpointError(
                f"{folder / name} differs from {MANIFEST} (SHA-256 mismatch): the checkpoint is corrupt"
            )
