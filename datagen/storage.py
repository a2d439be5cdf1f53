"""A dataset on disk: Parquet shards written atomically, and ``manifest.json`` beside them.

Layout (``docs/DATASET.md``)::

    DIR/manifest.json             configuration, provenance, counts, one entry per shard
    DIR/data/shard-00000.parquet  rows of datagen.schema.SCHEMA

``DIR/data`` alone is a plain Parquet dataset (``pandas.read_parquet(DIR / "data")``,
``pyarrow.dataset.dataset(...)``, ``datasets.load_dataset("parquet", data_dir=...)``).

A shard appears only complete: it is written to a hidden temporary file, flushed, then
renamed. :func:`read_dataset` checks every shard against the manifest (presence, row
count, SHA-256) and raises :class:`CorruptDataset` naming the first bad one.
"""

from __future__ import annotations

import json
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

from datagen.labels import best_columns, cone_columns, gradient_columns, true_columns
from datagen.schema import SCHEMA
from surrogate.errors import CorruptDataset
from surrogate.manifest import MANIFEST, atomic_write_bytes, sha256_file, write_json

DATA = "data"


def shard_path(folder: Path, shard: int) -> Path:
    """Path of shard number ``shard``."""
    return Path(folder) / DATA / f"shard-{shard:05d}.parquet"


OWNER_KEY = b"suf.dataset"
"""Parquet key-value metadata naming the dataset a shard belongs to: ``<config sha256>/<shard index>``."""
STATS_KEY = b"suf.stats"
"""Parquet key-value metadata: the JSON statistics of the run that built the shard (sampler
rejections, plan statuses), so that a shard adopted on resume brings its counts with it."""


def write_shard(
    folder: Path, shard: int, table: pa.Table, owner: str = "", stats: dict | None = None
) -> dict:
    """Write one shard atomically, stamped with ``owner`` (the dataset's config hash); returns its entry.

    ``stats`` (a JSON-ready dict) is stored in the shard's own metadata (:func:`shard_stats`).
    """
    if table.schema != SCHEMA:
        raise ValueError("shard table does not have the dataset schema")
    path = shard_path(folder, shard)
    path.parent.mkdir(parents=True, exist_ok=True)
    metadata = {OWNER_KEY: f"{owner}/{shard}".encode()}
    if stats is not None:
        metadata[STATS_KEY] = json.dumps(stats, sort_keys=True).encode()
    stamped = table.replace_schema_metadata(metadata)
    atomic_write_bytes(path, lambda fh: pq.write_table(stamped, fh, compression="zstd"))
    return {"file": f"{DATA}/{path.name}", "rows": table.num_rows, "sha256": sha256_file(path)}


def _shard_metadata(path: Path) -> dict:
    try:
        return pq.read_schema(path).metadata or {}
    except Exception as exc:
        raise CorruptDataset(f"{path} is not a readable Parquet file ({exc}); delete it") from exc


def shard_owner(path: Path) -> str:
    """The ``<config sha256>/<shard index>`` stamp of a shard file ('' if it has none)."""
    return _shard_metadata(path).get(OWNER_KEY, b"").decode()


def shard_stats(path: Path) -> dict | None:
    """The statistics a shard was written with (:func:`write_shard`); ``None`` if it has none."""
    raw = _shard_metadata(path).get(STATS_KEY)
    if raw is None:
        return None
    try:
        stats = json.loads(raw)
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise CorruptDataset(f"{path}: its statistics metadata is not valid JSON ({exc}); delete it") from exc
    if not isinstance(stats, dict):
        raise CorruptDataset(f"{path}: its statistics metadata is not a JSON object; delete it")
    return stats


def shard_entry(folder: Path, shard: int) -> dict:
    """Manifest entry of an existing shard, after reading its footer; raises :class:`CorruptDataset`."""
    path = shard_path(folder, shard)
    try:
        meta = pq.read_metadata(path)
        schema = pq.read_schema(path)
    except Exception as exc:
        raise CorruptDataset(
            f"{path} is not a readable Parquet file ({exc}); delete it to regenerate that shard"
        ) from exc
    if not schema.equals(SCHEMA, check_metadata=False):
        raise CorruptDataset(f"{path} has another schema than the dataset's; delete it to regenerate it")
    return {"file": f"{DATA}/{path.name}", "rows": meta.num_rows, "sha256": sha256_file(path)}


def write_manifest(folder: Path, manifest: dict) -> None:
    """Write ``manifest.json`` atomically."""
    write_json(Path(folder) / MANIFEST, manifest)


def read_manifest(folder: Path) -> dict:
    """The manifest of a dataset folder; :class:`CorruptDataset` if missing or unreadable."""
    folder = Path(folder)
    if not folder.exists():
        raise CorruptDataset(f"{folder} does not exist; give a dataset folder written by suf datagen")
    if not folder.is_dir():
        raise CorruptDataset(f"{folder} is a file, not a dataset folder")
    path = folder / MANIFEST
    try:
        manifest = json.loads(path.read_text())
    except FileNotFoundError as exc:
        raise CorruptDataset(f"{folder} has no {MANIFEST}; is it a dataset written by suf datagen?") from exc
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise CorruptDataset(f"{path} is not valid JSON: {exc}") from exc
    except OSError as exc:
        raise CorruptDataset(f"{path} cannot be read ({exc.strerror})") from exc
    needed = ("format", "robot", "complete", "config", "shards")
    if not isinstance(manifest, dict) or any(k not in manifest for k in needed):
        raise CorruptDataset(f"{path} is not a dataset manifest (a JSON object with {', '.join(needed)})")
    if not isinstance(manifest["shards"], list) or not all(isinstance(e, dict) for e in manifest["shards"]):
        raise CorruptDataset(f"{path}: 'shards' must be a list of shard entries")
    return manifest


def is_dataset(folder: Path) -> bool:
    """``folder`` holds a dataset manifest written by ``suf datagen`` (complete or not)."""
    try:
        return str(read_manifest(folder)["format"]).startswith("suf-dataset/")
    except CorruptDataset:
        return False


def manifest_sha256(folder: Path) -> str:
    """SHA-256 of the manifest file (it lists every shard's SHA-256, so it names the data)."""
    return sha256_file(Path(folder) / MANIFEST)


def _upgraded(table: pa.Table) -> pa.Table:
    """An older table in the current schema.

    /1: no ρ* or binding columns; /2: no gradients; /3: no cone; /4: no ρ_best.
    """
    n = table.num_rows
    defaults = {"affine_binding": "", **true_columns(None), **gradient_columns(None), **cone_columns(None),
                **best_columns(None)}  # fmt: skip
    for name, value in defaults.items():
        if name not in table.column_names:
            table = table.append_column(SCHEMA.field(name), pa.array([value] * n, SCHEMA.field(name).type))
    return table.select(SCHEMA.names).cast(SCHEMA)


def _read_entry(folder: Path, entry: dict, verify: bool) -> pa.Table:
    path = folder / entry["file"]
    if not path.is_file():
        raise CorruptDataset(f"{path} is listed in the manifest but missing")
    if verify and sha256_file(path) != entry["sha256"]:
        raise CorruptDataset(f"{path} differs from the manifest (SHA-256 mismatch): the shard is corrupt")
    try:
        table = pq.read_table(path)
        table = table.cast(SCHEMA) if table.schema.equals(SCHEMA, check_metadata=False) else _upgraded(table)
    except Exception as exc:
        raise CorruptDataset(f"{path} cannot be read as a SUF dataset shard: {exc}") from exc
    if table.num_rows != entry["rows"]:
        raise CorruptDataset(f"{path} has {table.num_rows} rows, the manifest says {entry['rows']}")
    return table


def _complete_manifest(folder: Path) -> dict:
    manifest = read_manifest(folder)
    if not manifest.get("complete"):
        raise CorruptDataset(f"{folder} is incomplete (an interrupted run); run the same suf datagen again")
    return manifest


def read_dataset(folder: Path, verify: bool = True) -> tuple[pa.Table, dict]:
    """All rows of a complete dataset and its manifest, each shard checked against the manifest.

    Shards of the older format ``suf-dataset/1`` are read with their ρ* columns not labelled.
    """
    folder = Path(folder)
    manifest = _complete_manifest(folder)
    tables = [_read_entry(folder, entry, verify) for entry in manifest["shards"]]
    return (pa.concat_tables(tables) if tables else SCHEMA.empty_table()), manifest


def read_shard(folder: str | Path, shard: int) -> pa.Table:
    """Shard number ``shard`` of a complete dataset, checked against its manifest."""
    folder = Path(folder)
    entries = {e["shard"]: e for e in _complete_manifest(folder)["shards"]}
    if shard not in entries:
        raise CorruptDataset(f"{folder} has no shard {shard} in its manifest")
    return _read_entry(folder, entries[shard], verify=True)


def shard_indices(folder: str | Path) -> list[tuple[int, int]]:
    """``(index, rows)`` of every shard of a complete dataset."""
    return [(e["shard"], e["rows"]) for e in _complete_manifest(Path(folder))["shards"]]
