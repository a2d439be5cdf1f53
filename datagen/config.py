"""The configuration of a ``suf datagen`` run: everything that determines a dataset's rows, and its bounds."""

from __future__ import annotations

import dataclasses
import hashlib
import json
from dataclasses import dataclass, field

from datagen.instances import InstanceSamplerConfig
from datagen.labels import LABELS, needs_cone
from datagen.sources import MotionConfig
from datagen.storage import shard_indices
from surrogate.errors import InvalidConfig, require
from trajopt.defaults import DEFAULTS
from trajopt.metrics.cone_volume import ForceCone
from trajopt.model.stances import StanceSamplerConfig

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
        if needs_cone(self.label) != (self.cone is not None):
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
