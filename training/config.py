"""The training configuration, torch-free so that the CLI reads its defaults without importing torch."""

from __future__ import annotations

from dataclasses import dataclass

from surrogate.errors import require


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

    def __post_init__(self) -> None:
        require(
            self.epochs >= 1 and self.batch >= 1 and self.patience >= 1,
            "epochs, batch and patience must be >= 1",
        )
        require(self.lr > 0 and self.weight_decay >= 0, "lr must be > 0 and weight_decay >= 0")
        require(self.seed >= 0, "seed must be >= 0")


FIT_DEFAULTS = FitConfig()
"""The defaults ``suf train`` shows and uses."""
