"""The PyTorch form of the surrogate, the one that is trained (``docs/DESIGN.md`` §7)."""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

from surrogate.network.arrays import MLPArrays, MLPConfig, weight_signs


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
        self.project()

    @torch.no_grad()
    def project(self) -> None:
        """Put every weight back into its allowed sign (:func:`~surrogate.network.arrays.weight_signs`).

        A no-op without ``config.concave_in``; training calls it after every step (projected
        gradient), so the network stays concave in those inputs.
        """
        if not self.config.concave_in:
            return
        linears = [m for m in self.net if isinstance(m, nn.Linear)]
        for layer, signs in zip(linears, weight_signs(self.config), strict=True):
            S = torch.as_tensor(signs, dtype=layer.weight.dtype)
            W = layer.weight
            W.masked_fill_(S == 0, 0.0)
            W.copy_(torch.where(S > 0, W.clamp(min=0.0), W))
            W.copy_(torch.where(S < 0, W.clamp(max=0.0), W))

    def set_normalisation(self, x_mean, x_std, y_mean, y_std) -> None:
        """Store the standardisation of inputs and target (from the training split)."""
        x_std = np.where(np.asarray(x_std) > 1e-12, x_std, 1.0)  # constant features pass through
        for name, value in (("x_mean", x_mean), ("x_std", x_std), ("y_mean", y_mean), ("y_std", y_std)):
            getattr(self, name).copy_(torch.as_tensor(np.asarray(value), dtype=getattr(self, name).dtype))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Predicted SUF [N], shape ``x.shape[:-1]``."""
        z = (x - self.x_mean) / self.x_std
        return self.y_mean + self.y_std * self.net(z).squeeze(-1)


def mlp_arrays(model: SufMLP) -> MLPArrays:
    """Export the weights and normalisation of ``model`` as NumPy arrays."""
    linears = [m for m in model.net if isinstance(m, nn.Linear)]

    def as_np(t):
        return t.detach().cpu().double().numpy().copy()

    return MLPArrays(
        config=model.config,
        weights=[as_np(m.weight) for m in linears],
        biases=[as_np(m.bias) for m in linears],
        x_mean=as_np(model.x_mean),
        x_std=as_np(model.x_std),
        y_mean=float(model.y_mean),
        y_std=float(model.y_std),
    )


def predict(model: SufMLP, X: np.ndarray) -> np.ndarray:
    """``ρ̂`` of the rows of ``X`` (float64, CPU, no gradients)."""
    with torch.no_grad():
        return model(torch.as_tensor(np.asarray(X, float), dtype=torch.float64)).numpy()
