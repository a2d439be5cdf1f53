"""The training configuration, torch-free so that the CLI reads its defaults without importing torch."""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

from surrogate.errors import require
from trajopt.measures import get_target, target_names

if TYPE_CHECKING:
    from trajopt.metrics.cone_volume import ForceCone


MAX_WIDTH = 4096
"""Most units of one hidden layer."""
MAX_LAYERS = 8
"""Most hidden layers."""
MAX_MEMBERS = 16
"""Most networks of an ensemble."""
MAX_HIDDEN_WEIGHTS = 50_000_000
"""Most hidden-to-hidden weights over the ensemble (float64 with AdamW's state: about 1.6 GB)."""
MAX_EPOCHS = 100_000
MAX_BATCH = 1 << 20
MAX_LR = 1.0
"""Largest AdamW learning rate (the targets are standardised; anything larger diverges)."""
DEVICES = ("cpu", "cuda")
MAX_STANCES = 1_000_000
"""Most random stances of one ``suf learn`` dataset (every row is held in memory to train)."""
MAX_PLANS = 10_000
"""Most task instances of one ``suf learn`` plans dataset (each is several IPOPT solves)."""
MAX_ROUNDS = 100
MAX_GRADIENTS = 64
"""Most directional-derivative labels per row (each is a feature-sized vector held per row)."""


def check_network(hidden: tuple[int, ...], members: int) -> None:
    """:class:`InvalidConfig` unless the ensemble is within the bounds above (checked before allocating)."""
    hidden = tuple(hidden)
    require(1 <= len(hidden) <= MAX_LAYERS,
            f"--hidden takes 1 to {MAX_LAYERS} layer widths, got {len(hidden)}")  # fmt: skip
    require(all(isinstance(h, int) and 1 <= h <= MAX_WIDTH for h in hidden),
            f"every --hidden width must be an integer in 1…{MAX_WIDTH}, got {list(hidden)}")  # fmt: skip
    require(isinstance(members, int) and 1 <= members <= MAX_MEMBERS,
            f"--members must be in 1…{MAX_MEMBERS}, got {members}")  # fmt: skip
    weights = members * sum(a * b for a, b in zip(hidden, hidden[1:]))
    require(weights <= MAX_HIDDEN_WEIGHTS,
            f"{members} network(s) of hidden {list(hidden)} have {weights:,} hidden weights, more than "
            f"{MAX_HIDDEN_WEIGHTS:,}; use fewer or narrower layers")  # fmt: skip


def _finite(**values: float) -> None:
    bad = [f"{k} {v}" for k, v in values.items() if not math.isfinite(v)]
    require(not bad, f"must be finite: {', '.join(bad)}")


@dataclass(frozen=True)
class FitConfig:
    """Optimiser settings of ``suf train``."""

    epochs: int = 400
    """Most passes over the training split."""
    batch: int = 256
    lr: float = 2e-3
    weight_decay: float = 1e-6
    patience: int = 40
    """Stop after this many epochs without a better validation loss."""
    seed: int = 0
    device: str = "cpu"
    sobolev: float = 0.0
    """Weight of the gradient-label loss (Sobolev training, DESIGN §7); 0: values only."""

    def __post_init__(self) -> None:
        sizes = (self.epochs <= MAX_EPOCHS, self.patience <= MAX_EPOCHS, self.batch <= MAX_BATCH)
        require(min(self.epochs, self.batch, self.patience) >= 1 and all(sizes),
                f"epochs and patience must be in 1…{MAX_EPOCHS}, batch in 1…{MAX_BATCH}")  # fmt: skip
        _finite(lr=self.lr, weight_decay=self.weight_decay, sobolev=self.sobolev)
        require(self.sobolev >= 0, f"sobolev must be >= 0, got {self.sobolev}")
        require(0 < self.lr <= MAX_LR and self.weight_decay >= 0,
                f"lr must be in (0, {MAX_LR:g}] and weight_decay >= 0, got {self.lr:g}, "
                f"{self.weight_decay:g}")  # fmt: skip
        require(self.seed >= 0, "seed must be >= 0")
        require(self.device in DEVICES, f"device must be one of {', '.join(DEVICES)}, got {self.device!r}")


FIT_DEFAULTS = FitConfig()
"""The defaults ``suf train`` shows and uses."""


@dataclass(frozen=True)
class LearnConfig:
    """Everything that determines a ``suf learn`` run's data and networks (not its budget or workers)."""

    robot: str
    """Registered robot name or path to a robot spec TOML."""
    target: str = "affine"
    tasks: tuple[str, ...] = ()
    """Tasks to plan; empty: every registered task for the robot's base (not footstep)."""
    stances: int = 20_000
    plans: int = 24
    """Task instances of the base plans dataset (torque and suf-exact knots)."""
    round_plans: int = 12
    """Fresh task instances planned by each round's surrogate."""
    max_rounds: int = 5
    hidden: tuple[int, ...] = (128, 128)
    members: int = 3
    kappa: float = 1.0
    """The planner's weight of the ensemble spread (``docs/DESIGN.md`` §7)."""
    trust_weight: float = 0.0
    plan_weight: float = 3.0
    """Loss weight of plan rows (stances: 1)."""
    error_tol: float = 2.0
    """[N] Mean |ρ̂ − ρ| on the round's own plans below which the loop may stop."""
    rise_tol: float = 0.02
    """Share of the exact gain a round must add to count as still rising."""
    epochs: int = 400
    finetune_epochs: int = 120
    seed: int = 0
    knots: tuple[int, ...] = (11, 21)
    gradients: int = 0
    """Directional derivatives of the affine SUF labelled per row (DESIGN §7); 0: none."""
    sobolev: float = 0.0
    """Weight of the gradient-label loss (needs ``gradients`` > 0)."""
    cone: ForceCone | None = None
    """Target ``cone``: the force cone of the cone-volume labels (DESIGN §4.1)."""
    concave: bool = False
    """Networks concave in the torques and forces by construction (softplus; DESIGN §7.2)."""

    def __post_init__(self) -> None:
        require(self.target in target_names(),
                f"target must be one of {', '.join(target_names())}, got {self.target!r}")  # fmt: skip
        measure = get_target(self.target)
        require(measure.needs_cone == (self.cone is not None),
                "the cone target needs a force cone, and a force cone needs the cone target")  # fmt: skip
        require(min(self.stances, self.plans, self.round_plans, self.members, self.epochs,
                    self.finetune_epochs) >= 1, "sizes, members and epochs must be >= 1")  # fmt: skip
        require(self.stances <= MAX_STANCES and max(self.plans, self.round_plans) <= MAX_PLANS,
                f"stances must be <= {MAX_STANCES:,} and plans <= {MAX_PLANS:,}")  # fmt: skip
        require(1 <= self.max_rounds <= MAX_ROUNDS,
                f"max_rounds must be in 1…{MAX_ROUNDS} (round 0 is measured by round 1's plans)")  # fmt: skip
        _finite(kappa=self.kappa, trust_weight=self.trust_weight, plan_weight=self.plan_weight,
                error_tol=self.error_tol, rise_tol=self.rise_tol, sobolev=self.sobolev)  # fmt: skip
        require(self.error_tol > 0 and self.rise_tol >= 0, "error_tol must be > 0 and rise_tol >= 0")
        require(min(self.kappa, self.trust_weight) >= 0 and self.plan_weight > 0, "weights must be >= 0")
        require(self.kappa == 0 or self.members >= 2,
                f"kappa {self.kappa:g} > 0 weighs the ensemble's spread: it needs --members >= 2 "
                "(or --kappa 0)")  # fmt: skip
        require(self.seed >= 0 and self.knots and min(self.knots) >= 3, "seed must be >= 0 and knots >= 3")
        require(0 <= self.gradients <= MAX_GRADIENTS and self.sobolev >= 0,
                f"gradients must be in 0…{MAX_GRADIENTS} and sobolev >= 0")  # fmt: skip
        check_network(self.hidden, self.members)
        require(not self.concave or min(self.hidden) >= 2,
                "a concave network needs every hidden layer at least 2 units wide")  # fmt: skip
        require(not self.concave or measure.concave_in_forces,
                "concave networks are for the affine SUF, which is concave in the forces")  # fmt: skip
        require(self.sobolev == 0 or (self.gradients > 0 and measure.gradient_labels),
                "sobolev > 0 needs gradient labels (gradients > 0) of the affine target")  # fmt: skip
        self.fit_config(0), self.fit_config(1)  # the derived optimiser settings are valid too

    def fit_config(self, r: int) -> FitConfig:
        """The optimiser settings of round ``r``: round 0 trains, later rounds fine-tune."""
        first = r == 0
        return FitConfig(epochs=self.epochs if first else self.finetune_epochs, patience=40 if first else 20,
                         seed=self.seed, sobolev=self.sobolev)  # fmt: skip

    @property
    def label(self) -> str:
        """Datagen labels of the target (:attr:`Measure.datagen_label`): the affine SUF and the target."""
        return get_target(self.target).datagen_label

    def as_dict(self) -> dict:
        """JSON-ready form, compared on resume (fields added later appear only when set)."""
        out = json.loads(json.dumps(dataclasses.asdict(self)))
        for name, default in {"gradients": 0, "sobolev": 0.0, "cone": None, "concave": False}.items():
            if out.get(name) == default:
                del out[name]
        return out
