"""Running ``suf datagen``: shards as independent jobs on a process pool or a Ray cluster.

:func:`generate` is resumable. Each shard is a pure function of the configuration and
its index; shards already on disk are checked and kept, missing ones are built, and the
manifest is rewritten after every finished shard. Re-running the same command after a
kill therefore loses no finished shard and never duplicates one.
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import importlib.metadata
import json
import os
import platform
import sys
import time
from collections import Counter
from collections.abc import Iterator
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from multiprocessing import get_context
from pathlib import Path

import pyarrow.parquet as pq
from tqdm import tqdm

from datagen.instances import InstanceSamplerConfig
from datagen.labels import LABELS, TRUE_LABELS
from datagen.schema import SCHEMA_VERSION, table_from_rows
from datagen.sources import MotionConfig, plan_rows, relabel_rows, stance_rows
from datagen.storage import (
    MANIFEST,
    CorruptDataset,
    is_dataset,
    manifest_sha256,
    read_manifest,
    shard_entry,
    shard_indices,
    shard_owner,
    shard_path,
    shard_stats,
    write_manifest,
    write_shard,
)
from datagen.workers import start_worker, workers_inherit_no_ctrl_c
from surrogate.errors import InvalidConfig, MissingDependency, SufError, require
from surrogate.files import exclusive, refuse_inside_output
from trajopt.defaults import DEFAULTS
from trajopt.metrics.cone_volume import ForceCone
from trajopt.model.robots import Robot, load_robot
from trajopt.model.stances import StanceSamplerConfig
from trajopt.transcription.solve import SolveOptions

SOURCES = ("stances", "plans", "dataset")
DEFAULT_SHARD_SIZE = {"stances": 250, "plans": 2, "dataset": 0}
"""Rows per shard for ``stances``; task instances per shard for ``plans``."""
MAX_SAMPLES = 10**8
"""Most stances or task instances of one dataset."""
MAX_SHARD_SIZE = {"stances": 100_000, "plans": 1_000, "dataset": 0}
"""Most work units per shard: one shard's rows are held in memory while it is built
(a plan instance gives up to a few hundred rows)."""
MAX_SHARDS = 100_000
"""Most shards of one dataset (the manifest lists each; ``shard-NNNNN.parquet`` has five digits)."""
MAX_GRADIENTS = 256
"""Most directional derivatives per row (each stores a direction of |θ| numbers)."""


@dataclass(frozen=True)
class DatagenConfig:
    """Everything that determines a dataset's rows."""

    robot: str
    """Registered robot name or path to a robot spec TOML."""
    source: str
    samples: int
    """Stances (``stances``) or task instances (``plans``); unused by ``dataset``."""
    seed: int = 0
    shard_size: int = 0
    """0: the source's default (:data:`DEFAULT_SHARD_SIZE`)."""
    objectives: tuple[str, ...] = ("torque", "suf-exact")
    """Plans only: the solutions whose knots are labelled."""
    checkpoint: str | None = None
    """Plans with ``suf-surrogate``: the surrogate checkpoint that plans."""
    max_iter: int = DEFAULTS.datagen_max_iter
    """Plans only: IPOPT iteration limit per solve."""
    stance_sampler: StanceSamplerConfig = field(
        default_factory=lambda: StanceSamplerConfig(lifted_fraction=0.25)
    )
    motion: MotionConfig = field(default_factory=MotionConfig)
    instances: InstanceSamplerConfig = field(default_factory=InstanceSamplerConfig)
    label: str = "affine"
    """Which SUF labels are computed: ``affine``, ``true`` (ρ*) or ``both`` (:mod:`datagen.labels`)."""
    tol: float = DEFAULTS.rho_star_tol
    """[N] Certified gap ``upper − lower`` at which ρ* stops (DESIGN §3.2)."""
    parent: str | None = None
    """Source ``dataset``: the dataset folder whose rows are re-labelled, shard by shard."""
    gradients: int = 0
    """Directional derivatives of the affine SUF per row (gradient labels, DESIGN §7); 0: none."""
    cone: ForceCone | None = None
    """Label ``cone``: the force cone ``C`` of the cone-volume labels (DESIGN §4.1)."""

    def __post_init__(self) -> None:
        if self.source not in SOURCES:
            raise InvalidConfig(f"source must be one of {SOURCES}, got {self.source!r}")
        if self.label not in LABELS:
            raise InvalidConfig(f"label must be one of {LABELS}, got {self.label!r}")
        if (self.label == "cone") != (self.cone is not None):
            raise InvalidConfig("the cone label needs a force cone (--cone-axis, --cone-angle), and a cone "
                                "needs --label cone")  # fmt: skip
        if (self.source == "dataset") != (self.parent is not None):
            raise InvalidConfig("the dataset source needs --from DIR, and --from needs --source dataset")
        if self.samples < 1 and self.source != "dataset":
            raise InvalidConfig("samples must be >= 1")
        require(self.shard_size >= 0, f"shard_size must be >= 0 (0: the default), got {self.shard_size}")
        self._check_sizes()
        require(
            self.tol > 0 and self.max_iter >= 1 and self.seed >= 0 and self.gradients >= 0,
            "tol must be > 0, max_iter >= 1, seed >= 0, gradients >= 0",
        )
        if self.source == "plans" and ("suf-surrogate" in self.objectives) != (self.checkpoint is not None):
            raise InvalidConfig("the suf-surrogate objective needs --checkpoint, and --checkpoint needs it")

    def _check_sizes(self) -> None:
        """Refuse sizes past the ``MAX_*`` bounds of this module, before anything is allocated."""
        if self.gradients > MAX_GRADIENTS:
            raise InvalidConfig(f"gradients must be <= {MAX_GRADIENTS} per row, got {self.gradients}")
        if self.source == "dataset":
            return
        if self.samples > MAX_SAMPLES:
            raise InvalidConfig(f"samples must be <= {MAX_SAMPLES}, got {self.samples}")
        if self.size > MAX_SHARD_SIZE[self.source]:
            raise InvalidConfig(f"shard size of the {self.source} source must be <= "
                                f"{MAX_SHARD_SIZE[self.source]}, got {self.size}")  # fmt: skip
        shards = -(-self.samples // self.size)
        if shards > MAX_SHARDS:
            raise InvalidConfig(f"{self.samples} samples in shards of {self.size} make {shards} shards, more "
                                f"than {MAX_SHARDS}: raise --shard-size")  # fmt: skip

    @property
    def size(self) -> int:
        """Work units per shard."""
        return self.shard_size or DEFAULT_SHARD_SIZE[self.source]

    def shards(self) -> list[tuple[int, int]]:
        """``(index, size)`` of every shard; the last may be smaller (``dataset``: the parent's shards)."""
        if self.source == "dataset":
            return shard_indices(self.parent)
        n, s = self.samples, self.size
        return [(i, min(s, n - i * s)) for i in range((n + s - 1) // s)]

    def as_dict(self) -> dict:
        """JSON-ready form, stored in the manifest and compared on resume.

        Fields added later (:data:`LATER_FIELDS`) appear only when not at their default,
        so the datasets made before them keep their configuration and hash.
        """
        out = json.loads(json.dumps(dataclasses.asdict(self), default=str))
        for name, default in LATER_FIELDS.items():
            if out.get(name) == default:
                del out[name]
        return out

    def sha256(self) -> str:
        """Hash of :meth:`as_dict`; every shard is stamped with it (:func:`datagen.storage.shard_owner`)."""
        return hashlib.sha256(json.dumps(self.as_dict(), sort_keys=True).encode()).hexdigest()


LATER_FIELDS = {"gradients": 0, "cone": None}
"""Configuration fields added after datasets were made, with the default that leaves them out."""


class WorkerDied(SufError, RuntimeError):
    """A worker process died (killed, out of memory) before it returned its shard."""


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
            from trajopt.transcription.objectives.suf_surrogate import load_surrogate

            surrogate = load_surrogate(robot, cfg.checkpoint)
        options = SolveOptions(max_iter=cfg.max_iter)
        rows, stats = plan_rows(robot, cfg.seed, job.shard, job.size, cfg.instances, cfg.objectives,
                                surrogate, options, cfg.label, cfg.tol, cfg.gradients, cfg.cone)  # fmt: skip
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
    from trajopt.suf.affine import suf_settings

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


def _existing(folder: Path, cfg: DatagenConfig, robot: Robot) -> dict[int, dict]:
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
        _check_same_robot(folder, old, robot)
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


def _check_same_robot(folder: Path, manifest: dict, robot: Robot) -> None:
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


def _process_pool(jobs: list[ShardJob], workers: int) -> Iterator[dict]:
    """Shards on ``workers`` processes; any exception here (Ctrl-C) or closing the stream stops them at once.

    Workers never see Ctrl-C (the parent stops them) and die with the parent (:mod:`datagen.workers`).
    """
    pool = ProcessPoolExecutor(max_workers=min(workers, max(len(jobs), 1)), mp_context=get_context("spawn"),
                               initializer=start_worker, initargs=(os.getpid(),))  # fmt: skip
    try:
        with workers_inherit_no_ctrl_c():  # every worker starts on submit
            futures = [pool.submit(run_shard, j) for j in jobs]
        for f in as_completed(futures):
            try:
                entry = f.result()
            except BrokenProcessPool as exc:
                raise WorkerDied(f"a datagen worker process died ({exc}); the finished shards are kept: "
                                 "run the same command again to resume") from None  # fmt: skip
            yield entry
    except BaseException:
        _stop(pool)
        raise
    pool.shutdown(wait=True)


def _stop(pool: ProcessPoolExecutor) -> None:
    """Cancel the queued shards and terminate the workers now.

    A shard a worker was writing is a hidden temporary file, removed on resume.
    """
    processes = list((pool._processes or {}).values())  # noqa: SLF001 (no public handle before 3.14)
    pool.shutdown(wait=False, cancel_futures=True)
    for p in processes:
        with contextlib.suppress(Exception):
            p.terminate()
    for p in processes:
        with contextlib.suppress(Exception):
            p.join(timeout=10)


def _ray_connect(workers: int, address: str | None):
    """Import Ray and start (or join, at ``address``) its cluster; one clear error if it cannot."""
    try:
        import ray
    except ImportError as exc:
        raise MissingDependency("the ray backend needs Ray: pip install 'robust-suf[ray]'") from exc
    local = address in (None, "local")
    try:
        ray.init(address=address, num_cpus=workers if local else None, ignore_reinit_error=True,
                 include_dashboard=False, log_to_driver=False)  # fmt: skip
    except Exception as exc:  # ConnectionError, a bad address, a cluster that does not answer
        ray.shutdown()
        where = "start a local Ray cluster" if local else f"connect to the Ray cluster at --address {address}"
        cause = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
        raise InvalidConfig(f"cannot {where}: {cause}") from None
    return ray


def _ray(ray, jobs: list[ShardJob]) -> Iterator[dict]:
    """The shards of ``jobs`` run on the cluster :func:`_ray_connect` joined, in the order they finish."""
    remote = ray.remote(num_cpus=1)(run_shard)
    pending = [remote.remote(j) for j in jobs]
    while pending:
        done, pending = ray.wait(pending, num_returns=1)
        yield ray.get(done[0])


def _serial(jobs: list[ShardJob]) -> Iterator[dict]:
    for j in jobs:
        yield run_shard(j)


def generate(
    cfg: DatagenConfig,
    folder: str | Path,
    workers: int = 1,
    backend: str = "process",
    address: str | None = None,
    progress: bool = True,
) -> dict:
    """Build (or finish) the dataset of ``cfg`` in ``folder``; returns the final manifest."""
    folder = Path(folder)
    check_out_folder(folder)
    with exclusive(folder, "--out"):
        check_out_folder(folder)  # again, now that no other run can change it
        return _generate(cfg, folder, workers, backend, address, progress)


def _generate(cfg: DatagenConfig, folder: Path, workers: int, backend: str, address: str | None,
              progress: bool) -> dict:  # fmt: skip
    """:func:`generate`, with ``folder`` checked and locked."""
    robot = load_robot(cfg.robot)
    if cfg.cone is not None and robot.spec.floating_base:
        raise InvalidConfig(f"cone-volume labels are defined for fixed-base robots; {robot.name} has a "
                            "floating base")  # fmt: skip
    if cfg.parent is not None:
        parent = read_manifest(Path(cfg.parent))
        if parent.get("robot") != robot.name:
            raise CorruptDataset(f"{cfg.parent} is a dataset of another robot than {robot.name}")
        _check_same_robot(Path(cfg.parent), parent, robot)
    done = _existing(folder, cfg, robot)
    if backend not in ("process", "ray"):
        raise InvalidConfig(f"backend must be 'process' or 'ray', got {backend!r}")
    ray = _ray_connect(workers, address) if backend == "ray" else None  # before anything is written
    try:
        return _build(cfg, folder, workers, ray, robot, done, progress)
    finally:
        if ray is not None:
            ray.shutdown()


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
        stream = _ray(ray, jobs)
    else:
        stream = _process_pool(jobs, workers) if workers > 1 else _serial(jobs)
    bar = tqdm(total=len(cfg.shards()), initial=len(done), unit="shard", desc=f"datagen {cfg.source}",
               disable=not progress)  # fmt: skip
    with contextlib.closing(stream), bar:  # closing the stream stops its workers (Ctrl-C, an error)
        for entry in stream:
            done[entry["shard"]] = entry
            save(False)
            bar.update(1)
    save(True)
    return manifest
