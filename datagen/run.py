"""Running ``suf datagen``: shards as independent jobs on a process pool or a Ray cluster.

:func:`generate` is resumable. Each shard is a pure function of the configuration and
its index; shards already on disk are checked and kept, missing ones are built, and the
manifest is rewritten after every finished shard. Re-running the same command after a
kill therefore loses no finished shard and never duplicates one.
"""

from __future__ import annotations

import contextlib
import dataclasses
import importlib.metadata
import platform
import sys
import time
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

import pyarrow.parquet as pq
from tqdm import tqdm

from datagen.backends import WorkerDied, check_backend, process_pool, ray_session, ray_stream, serial
from datagen.config import DatagenConfig
from datagen.labels import TRUE_LABELS
from datagen.resume import check_out_folder, check_same_robot, existing_shards
from datagen.schema import SCHEMA_VERSION, table_from_rows
from datagen.sources import plan_rows, relabel_rows, stance_rows
from datagen.storage import CorruptDataset, manifest_sha256, read_manifest, write_manifest, write_shard
from surrogate.errors import InvalidConfig
from surrogate.files import exclusive
from trajopt.model.robots import Robot, load_robot
from trajopt.transcription.solve import SolveOptions

__all__ = ["DatagenConfig", "WorkerDied", "generate", "run_shard"]


@dataclass(frozen=True)
class ShardJob:
    """One shard to build: picklable, so it runs in another process or on a Ray worker."""

    config: DatagenConfig
    shard: int
    size: int
    folder: str


def run_shard(job: ShardJob) -> dict:
    """Build, label and write one shard; returns its manifest entry."""
    cfg = job.config
    start = time.perf_counter()
    robot = load_robot(cfg.robot)
    if cfg.source == "stances":
        rows, stats = stance_rows(robot, cfg.seed, job.shard, job.size, cfg.stance_sampler, cfg.motion,
                                  cfg.label, cfg.tol, cfg.gradients, cfg.cone)  # fmt: skip
    elif cfg.source == "dataset":
        rows, stats = relabel_rows(robot, cfg.parent, job.shard, cfg.label, cfg.tol, cfg.gradients, cfg.seed,
                                   cfg.cone)  # fmt: skip
    else:
        surrogate = None
        if cfg.checkpoint is not None:
            from trajopt.transcription.surrogate_binding import load_surrogate

            surrogate = load_surrogate(robot, cfg.checkpoint)
        options = SolveOptions(max_iter=cfg.max_iter)
        rows, stats = plan_rows(robot, cfg.seed, job.shard, job.size, cfg.instances, cfg.objectives,
                                surrogate, options, cfg.label, cfg.tol, cfg.gradients, cfg.cone,
                                stride=cfg.size)  # fmt: skip
    counted = {"rejected": dict(stats.rejected), "plans": dict(stats.plans)}
    entry = write_shard(Path(job.folder), job.shard, table_from_rows(rows), cfg.sha256(), counted)
    return {**entry, "shard": job.shard, "seconds": time.perf_counter() - start, **counted}


def _versions() -> dict:
    names = ("robust-suf", "pin", "example-robot-data", "casadi", "clarabel", "highspy", "numpy", "torch",
             "pyarrow")  # fmt: skip
    out = {"python": platform.python_version()}
    for name in names:
        try:
            out[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            out[name] = None
    return out


def _provenance(robot: Robot, cfg: DatagenConfig) -> dict:
    from trajopt.suf.certify import suf_settings

    settings = suf_settings()
    clarabel = {k: getattr(settings, k) for k in dir(settings) if not k.startswith("_")
                and isinstance(getattr(settings, k), (int, float, bool, str))}  # fmt: skip
    return {
        "robot_spec": robot.spec.as_dict(),
        "robot_identity": robot.identity,
        "urdf_sha256": robot.urdf_sha256,
        "suf_solver": {"name": "clarabel", "settings": clarabel, "program": "affine SUF, DESIGN §3.1"},
        "true_suf_solver": {
            "name": "highs (dual simplex, warm-started radial LPs)",
            "tol": cfg.tol,
            "program": "true SUF ρ*, iterative inner-hull refinement, DESIGN §3.2",
        }
        if cfg.label in TRUE_LABELS
        else None,
        "parent": {
            "folder": cfg.parent,
            "manifest_sha256": manifest_sha256(Path(cfg.parent)),
            "command": read_manifest(Path(cfg.parent)).get("command"),
        }
        if cfg.parent
        else None,
        "plan_solver": dataclasses.asdict(SolveOptions(max_iter=cfg.max_iter))
        if cfg.source == "plans"
        else None,
        "versions": _versions(),
        "command": " ".join(sys.argv),
    }


def _counts(folder: Path, entries: list[dict]) -> dict:
    status, true_status, plans, rejected, cone, best = (Counter() for _ in range(6))
    for e in entries:
        path = folder / e["file"]
        present = pq.read_schema(path).names
        names = ["status", "true_status"] + [c for c in ("cone_status", "best_status") if c in present]
        cols = pq.read_table(path, columns=names).to_pydict()
        status.update(cols["status"])
        true_status.update(cols["true_status"])
        cone.update(cols.get("cone_status", []))
        best.update(cols.get("best_status", []))
        plans.update(e.get("plans", {}))
        rejected.update(e.get("rejected", {}))
    return {"rows": sum(e["rows"] for e in entries), "suf_status": dict(status),
            "true_suf_status": dict(true_status), "cone_status": dict(cone), "best_status": dict(best),
            "plan_status": dict(plans),
            "sampler_rejections": dict(rejected)}  # fmt: skip


def generate(
    cfg: DatagenConfig,
    folder: str | Path,
    workers: int = 1,
    backend: str = "process",
    address: str | None = None,
    progress: bool = True,
    ray=None,
) -> dict:
    """Build (or finish) the dataset of ``cfg`` in ``folder``; returns the final manifest.

    ``backend`` ``ray`` joins the cluster at ``address`` (default: starts a local one) for this
    dataset only, unless ``ray`` is a cluster already joined (:func:`datagen.backends.ray_session`),
    which is used and left open.
    """
    check_backend(backend, address)
    if ray is not None and backend != "ray":
        raise InvalidConfig(f"a joined Ray cluster was given to the {backend} backend")
    folder = Path(folder)
    check_out_folder(folder)
    with exclusive(folder, "--out"):
        check_out_folder(folder)  # again, now that no other run can change it
        return _generate(cfg, folder, workers, backend, address, progress, ray)


def _generate(cfg: DatagenConfig, folder: Path, workers: int, backend: str, address: str | None,
              progress: bool, ray) -> dict:  # fmt: skip
    """:func:`generate`, with ``folder`` checked and locked."""
    robot = load_robot(cfg.robot)
    if cfg.cone is not None and robot.spec.floating_base:
        raise InvalidConfig(f"cone-volume labels are defined for fixed-base robots; {robot.name} has a "
                            "floating base")  # fmt: skip
    if cfg.parent is not None:
        parent = read_manifest(Path(cfg.parent))
        if parent.get("robot") != robot.name:
            raise CorruptDataset(f"{cfg.parent} is a dataset of another robot than {robot.name}")
        check_same_robot(Path(cfg.parent), parent, robot)
    done = existing_shards(folder, cfg, robot)
    if backend == "ray" and ray is None:
        with ray_session(workers, address) as joined:  # before anything is written
            return _build(cfg, folder, workers, joined, robot, done, progress)
    return _build(cfg, folder, workers, ray, robot, done, progress)


def _build(cfg: DatagenConfig, folder: Path, workers: int, ray, robot: Robot, done: dict,
           progress: bool) -> dict:  # fmt: skip
    """Write the manifest and every missing shard (on the cluster ``ray``, or local processes)."""
    manifest = {"format": SCHEMA_VERSION, "robot": robot.name, "complete": False, "config": cfg.as_dict(),
                **_provenance(robot, cfg), "shards": []}  # fmt: skip

    def save(complete: bool) -> None:
        manifest["shards"] = sorted(done.values(), key=lambda e: e["shard"])
        manifest["complete"] = complete
        if complete:
            manifest["counts"] = _counts(folder, manifest["shards"])
        write_manifest(folder, manifest)

    folder.mkdir(parents=True, exist_ok=True)  # only once the configuration and the folder are checked
    save(False)
    jobs = [ShardJob(cfg, i, n, str(folder)) for i, n in cfg.shards() if i not in done]
    if ray is not None:
        stream = ray_stream(ray, run_shard, jobs)
    else:
        stream = process_pool(run_shard, jobs, workers) if workers > 1 else serial(run_shard, jobs)
    bar = tqdm(total=len(cfg.shards()), initial=len(done), unit="shard", desc=f"datagen {cfg.source}",
               disable=not progress)  # fmt: skip
    with contextlib.closing(stream), bar:  # closing the stream stops its workers (Ctrl-C, an error)
        for entry in stream:
            done[entry["shard"]] = entry
            save(False)
            bar.update(1)
    save(True)
    return manifest
