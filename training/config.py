"""The training configuration, torch-free so that the CLI reads its defaults without importing torch."""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass
from typing import TYPE_CHECKING

from surrogate.errors import require

if TYPE_CHECKING:
    from trajopt.metrics.cone_volume import ForceCone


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
        require(
            self.epochs >= 1 and self.batch >= 1 and self.patience >= 1,
            "epochs, batch and patience must be >= 1",
        )
        require(self.sobolev >= 0, f"sobolev must be >= 0, got {self.sobolev}")
        require(self.lr > 0 and self.weight_decay >= 0, "lr must be > 0 and weight_decay >= 0")
        require(self.seed >= 0, "seed must be >= 0")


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
        require(
            self.target in ("affine", "true", "cone", "best"),
            f"target must be affine, true, cone or best, got {self.target!r}",
        )
        require((self.target == "cone") == (self.cone is not None),
                "the cone target needs a force cone, and a force cone needs the cone target")  # fmt: skip
        require(min(self.stances, self.plans, self.round_plans, self.members, self.epochs,
                    self.finetune_epochs) >= 1, "sizes, members and epochs must be >= 1")  # fmt: skip
        require(self.max_rounds >= 1, "max_rounds must be >= 1 (round 0 is measured by round 1's plans)")
        require(self.error_tol > 0 and self.rise_tol >= 0, "error_tol must be > 0 and rise_tol >= 0")
        require(min(self.kappa, self.trust_weight) >= 0 and self.plan_weight > 0, "weights must be >= 0")
        require(self.seed >= 0 and min(self.knots) >= 3, "seed must be >= 0 and knots >= 3")
        require(self.gradients >= 0 and self.sobolev >= 0, "gradients and sobolev must be >= 0")
        require(not self.concave or self.target == "affine",
                "concave networks are for the affine SUF, which is concave in the forces")  # fmt: skip
        require(self.sobolev == 0 or (self.gradients > 0 and self.target == "affine"),
                "sobolev > 0 needs gradient labels (gradients > 0) of the affine target")  # fmt: skip

    @property
    def label(self) -> str:
        """Datagen labels: the affine SUF, plus ρ* bounds for a ``true`` target or the cone volume."""
        return {"affine": "affine", "true": "both", "cone": "cone", "best": "best"}[self.target]

    def as_dict(self) -> dict:
        """JSON-ready form, compared on resume (fields added later appear only when set)."""
        out = json.loads(json.dumps(dataclasses.asdict(self)))
        for name, default in {"gradients": 0, "sobolev": 0.0, "cone": None, "concave": False}.items():
            if out.get(name) == default:
                del out[name]
        return out
