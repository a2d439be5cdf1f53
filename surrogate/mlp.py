"""The SUF surrogate network: a smooth MLP with its input/target standardisation inside.

Smooth activations only (IPOPT needs second derivatives of the embedded network). The
weights live in a PyTorch module for training; :mod:`surrogate.casadi_export` rebuilds the
same function as a native CasADi expression from the plain arrays of :func:`mlp_arrays`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import torch
from torch import nn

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
            raise ValueError(
                f"activation {self.activation!r} is not smooth or not supported; use {ACTIVATIONS}"
            )
        if self.in_dim < 1 or not self.hidden or min(self.hidden) < 1:
            raise ValueError("in_dim and every hidden width must be >= 1")


def _activation(name: str) -> nn.Module:
    return {"silu": nn.SiLU(), "tanh": nn.Tanh(), "softplus": nn.Softplus()}[name]


class SufMLP(nn.Module):
    """``ρ̂(x) = μ_y + σ_y · net((x − μ_x) / σ_x)``, a scalar per row of ``x``."""

    def __init__(self, config: MLPConfig):
        super().__init__()
        self.config = config
        layers: list[nn.Module] = []
        width = config.in_dim
        for h in config.hidden:
            layers += [nn.Linear(width, h), _activation(config.activation)]
            width = h
        layers.append(nn.Linear(width, 1))
        self.net = nn.Sequential(*layers)
        self.register_buffer("x_mean", torch.zeros(config.in_dim))
        self.register_buffer("x_std", torch.ones(config.in_dim))
        self.register_buffer("y_mean", torch.zeros(()))
        self.register_buffer("y_std", torch.ones(()))

    def set_normalisation(self, x_mean, x_std, y_mean, y_std) -> None:
        """Store the standardisation of inputs and target (from the training split)."""
        x_std = np.where(np.asarray(x_std) > 1e-12, x_std, 1.0)  # constant features pass through
        for name, value in (("x_mean", x_mean), ("x_std", x_std), ("y_mean", y_mean), ("y_std", y_std)):
            getattr(self, name).copy_(torch.as_tensor(np.asarray(value), dtype=getattr(self, name).dtype))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Predicted SUF [N], shape ``x.shape[:-1]``."""
        z = (x - self.x_mean) / self.x_std
        return self.y_mean + self.y_std * self.net(z).squeeze(-1)


@dataclass(frozen=True)
class MLPArrays:
    """Plain float64 arrays of a :class:`SufMLP`: enough to rebuild it anywhere."""

    config: MLPConfig
    weights: list[np.ndarray] = field(default_factory=list)
    biases: list[np.ndarray] = field(default_factory=list)
    x_mean: np.ndarray = field(default_factory=lambda: np.zeros(0))
    x_std: np.ndarray = field(default_factory=lambda: np.zeros(0))
    y_mean: float = 0.0
    y_std: float = 1.0


def mlp_arrays(model: SufMLP) -> MLPArrays:
    """Export the weights and normalisation of ``model`` as numpy arrays."""
    linears = [m for m in model.net if isinstance(m, nn.Linear)]
    as_np = lambda t: t.detach().cpu().double().numpy().copy()  # noqa: E731
    return MLPArrays(
        config=model.config,
        weights=[as_np(m.weight) for m in linears],
        biases=[as_np(m.bias) for m in linears],
        x_mean=as_np(model.x_mean),
        x_std=as_np(model.x_std),
        y_mean=float(model.y_mean),
        y_std=float(model.y_std),
    )


def _activation_np(name: str, z: np.ndarray) -> np.ndarray:
    if name == "silu":
        return z / (1.0 + np.exp(-z))
    if name == "tanh":
        return np.tanh(z)
    return np.where(z > 20, z, np.log1p(np.exp(np.minimum(z, 20))))  # softplus, as torch's


def mlp_numpy(arrays: MLPArrays, X: np.ndarray) -> np.ndarray:
    """``ρ̂`` of the rows of ``X`` in plain NumPy (no framework overhead: a few µs per state)."""
    h = (np.atleast_2d(X) - arrays.x_mean) / arrays.x_std
    last = len(arrays.weights) - 1
    for i, (W, b) in enumerate(zip(arrays.weights, arrays.biases, strict=True)):
        h = h @ W.T + b
        if i < last:
            h = _activation_np(arrays.config.activation, h)
    return arrays.y_mean + arrays.y_std * h[:, 0]
