"""Resuming a ``suf datagen`` run: which shards in a folder are this dataset's, which folders may hold one."""

from __future__ import annotations

import os
from pathlib import Path

from datagen.config import DatagenConfig
from datagen.storage import (
    MANIFEST,
    CorruptDataset,
    is_dataset,
    read_manifest,
    shard_entry,
    shard_owner,
    shard_path,
    shard_stats,
)
from surrogate.errors import InvalidConfig
from surrogate.files import refuse_inside_output
from trajopt.model.robots import Robot


def existing_shards(folder: Path, cfg: DatagenConfig, robot: Robot) -> dict[int, dict]:
    """Finished shards already in ``folder`` (checked), after checking the manifest's config.

    A shard the manifest lists must have its SHA-256; an unlisted one (a run killed between
    writing it and updating the manifest) is kept only if it is stamped with this config.
    Any other file under ``data/`` is refused: it is not this dataset's, and it would break
    ``pandas.read_parquet(DIR / "data")``. The manifest's robot must be ``robot`` (its identity).

    A shard's statistics are read from the shard itself (:func:`datagen.storage.shard_stats`);
    an unlisted shard written before shards carried them is built again.
    """
    if (folder / MANIFEST).exists():
        old = read_manifest(folder)
        old_config, new_config = old.get("config"), cfg.as_dict()
        if old_config != new_config:
            differ = sorted(k for k in set(old_config or {}) | set(new_config)
                            if (old_config or {}).get(k) != new_config.get(k))  # fmt: skip
            raise CorruptDataset(
                f"{folder} holds a dataset made with another configuration (it differs in "
                f"{', '.join(differ)}; a robot is recorded as given, spec path included); use a new --out"
            )
        check_same_robot(folder, old, robot)
        known = {e["shard"]: e for e in old.get("shards", [])}
    else:
        known = {}
    for stale in folder.glob("data/.shard-*.tmp-*"):
        stale.unlink()
    expected = {shard_path(folder, index).name: index for index, _ in cfg.shards()}
    foreign = [p for p in sorted((folder / "data").glob("*")) if p.name not in expected]
    if foreign:
        names = ", ".join(p.name for p in foreign)
        raise CorruptDataset(
            f"{folder / 'data'} holds files that are not shards of this dataset: {names}; "
            "move them out or use an empty --out"
        )
    done = {}
    for index, _ in cfg.shards():
        path = shard_path(folder, index)
        if not path.exists():
            continue
        entry = shard_entry(folder, index)
        listed = known.get(index, {})
        if listed and listed["sha256"] != entry["sha256"]:
            raise CorruptDataset(
                f"{path} differs from the manifest (SHA-256 mismatch); delete it to regenerate it"
            )
        if not listed and shard_owner(path) != f"{cfg.sha256()}/{index}":
            raise CorruptDataset(
                f"{path} is not listed in the manifest and was not written for this configuration: "
                "move it out of the folder or use an empty --out"
            )
        stats = shard_stats(path)
        if stats is None and not listed:
            continue  # an older unlisted shard without its statistics: built again, identically
        done[index] = {**listed, **entry, **(stats or {}), "shard": index}
    return done


def check_same_robot(folder: Path, manifest: dict, robot: Robot) -> None:
    """Refuse a dataset whose rows were labelled with another robot than ``robot`` (identity hash)."""
    if manifest.get("robot_identity") == robot.identity:
        return
    spec, now = manifest.get("robot_spec") or {}, robot.spec.as_dict()
    fields = sorted(k for k in set(spec) | set(now) if spec.get(k) != now.get(k))
    if manifest.get("urdf_sha256") != robot.urdf_sha256:
        fields.append("URDF file content")
    if not fields and "robot_identity" not in manifest:
        return  # a manifest older than robot identities: its spec and URDF are this robot's
    what = ", ".join(fields) or "its identity hash"
    raise CorruptDataset(
        f"{folder} was labelled with another {robot.name} than this one (it differs in {what}); "
        "use a new --out folder"
    )


def check_out_folder(folder: Path) -> None:
    """Refuse an ``--out`` inside a dataset, or a non-empty folder that holds no dataset."""
    folder = Path(folder)
    for above in Path(os.path.abspath(folder)).parents:
        if is_dataset(above):
            raise InvalidConfig(f"--out {folder} is inside the dataset {above}; choose a folder outside it")
    refuse_inside_output(folder)  # nor inside a checkpoint, plan, analysis or RL run
    if folder.exists() and not folder.is_dir():
        raise InvalidConfig(f"--out {folder} exists and is not a folder")
    if not folder.exists() or is_dataset(folder):
        return
    kept = {"data"} | {p.name for p in folder.glob(f".{MANIFEST}.tmp-*")}
    other = sorted(p.name for p in folder.iterdir() if p.name not in kept)
    if other or ((folder / "data").exists() and not (folder / "data").is_dir()):
        names = ", ".join(other[:5]) + (", …" if len(other) > 5 else "") or "data"
        raise InvalidConfig(
            f"--out {folder} is not empty and holds no dataset ({names}); choose a new or empty folder"
        )
