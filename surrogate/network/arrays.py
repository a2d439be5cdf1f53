"""The surrogate's architecture and weights as plain arrays, and its NumPy forward pass.

``ρ̂(x) = μ_y + σ_y · net((x − μ_x) / σ_x)`` with smooth activations only (IPOPT needs
second derivatives of the embedded network). Torch-free.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from surrogate.errors import InvalidConfig

ACTIVATIONS = ("silu", "tanh", "softplus")


@dataclass(frozen=True)
class MLPConfig:
    """Architecture of the surrogate."""

    in_dim: int
    """Number of input features."""
    hidden: tuple[int, ...] = (128, 128, 128)
    """Width of each hidden layer."""
    activation: str = "silu"
    """Smooth activation: silu, tanh or softplus."""

    def __post_init__(self) -> None:
        if self.activation not in ACTIVATIONS:
            raise InvalidConfig(
                f"activation {self.activation!r} is not smooth or not supported; use {ACTIVATIONS}"
            )
        if self.in_dim < 1 or not self.hidden or min(self.hidden) < 1:
            raise InvalidConfig("in_dim and every hidden width must be >= 1")


@dataclass(frozen=True)
class MLPArrays:
    """Plain float64 arrays of a trained network: enough to rebuild it anywhere."""

    config: MLPConfig
    weights: list[np.ndarray] = field(default_factory=list)
    biases: list[np.ndarray] = field(default_factory=list)
    x_mean: np.ndarray = field(default_factory=lambda: np.zeros(0))
    x_std: np.ndarray = field(default_factory=lambda: np.zeros(0))
    y_mean: float = 0.0
    y_std: float = 1.0


def activation_numpy(name: str, z: np.ndarray) -> np.ndarray:
    """The smooth activation ``name`` on an array (softplus as torch's: linear above 20)."""
    if name == "silu":
        return z / (1.0 + np.exp(-z))
    if name == "tanh":
        return np.tanh(z)
    if name == "softplus":
        return np.where(z > 20, z, np.log1p(np.exp(np.minimum(z, 20))))
    raise InvalidConfig(f"unsupported activation {name!r}; use {ACTIVATIONS}")


def mlp_numpy(arrays: MLPArrays, X: np.ndarray) -> np.ndarray:
    """``ρ̂`` of the rows of ``X`` in plain NumPy (no framework overhead: a few µs per state)."""
    h = (np.atleast_2d(X) - arrays.x_mean) / arrays.x_std
    last = len(arrays.weights) - 1
    for i, (W, b) in enumerate(zip(arrays.weights, arrays.biases, strict=True)):
        h = h @ W.T + b
        if i < last:
            h = activation_numpy(arrays.config.activation, h)
    return arrays.y_mean + arrays.y_std * h[:, 0]


@dataclass(frozen=True)
class StackedEnsemble:
    """An ensemble's mean folded into one wider network, for a fast forward pass of one state.

    Member ``i``'s input normalisation is folded into its first layer
    (``W₁ᵢ/σᵢ``, ``b₁ᵢ − W₁ᵢμᵢ/σᵢ``), the hidden layers are stacked (first) and block-diagonal
    (the rest), and the output layer carries each member's output scale divided by the
    count. So ``mean(x)`` is ``mean_i mlp_numpy(member_i, x)``, the ensemble's prediction, in
    one matrix-vector product per layer.
    """

    activation: str
    weights: tuple[np.ndarray, ...]
    biases: tuple[np.ndarray, ...]

    @classmethod
    def of(cls, members) -> StackedEnsemble:
        """Fold ``members`` (:class:`MLPArrays` of equal configs)."""
        from scipy.linalg import block_diag

        configs = {(m.config.in_dim, tuple(m.config.hidden), m.config.activation) for m in members}
        if len(configs) != 1:
            raise InvalidConfig(f"folded members must share one architecture, got {sorted(configs)}")
        n = len(members)
        first = [m.weights[0] / m.x_std for m in members]
        weights = [np.vstack(first)]
        biases = [np.concatenate([m.biases[0] - W @ m.x_mean for m, W in zip(members, first)])]
        for layer in range(1, len(members[0].weights) - 1):
            weights.append(block_diag(*[m.weights[layer] for m in members]))
            biases.append(np.concatenate([m.biases[layer] for m in members]))
        weights.append(np.hstack([m.y_std * m.weights[-1] for m in members]) / n)
        biases.append(np.array([np.mean([m.y_mean + m.y_std * m.biases[-1][0] for m in members])]))
        return cls(members[0].config.activation, tuple(weights), tuple(biases))

    def mean(self, x: np.ndarray) -> float:
        """The members' mean ``ρ̂`` of one feature vector."""
        h = np.asarray(x, float)
        for W, b in zip(self.weights[:-1], self.biases[:-1], strict=True):
            h = activation_numpy(self.activation, W @ h + b)
        return float((self.weights[-1] @ h)[0] + self.biases[-1][0])
