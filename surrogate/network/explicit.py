"""Value, gradient and exact Hessian of the network for many inputs at once, in NumPy (BLAS).

For ``a_1 = W_1 z + b_1``, ``h_l = σ(a_l)``, ``a_{l+1} = W_{l+1} h_l + b_{l+1}`` and the output
``y = w_o h_L + b_o``, with ``J_l = ∂a_l/∂z`` and ``δ_l = ∂y/∂h_l``:
``∇²_z y = Σ_l J_lᵀ diag(σ''(a_l) ⊙ δ_l) J_l``. Every product is a batched matrix product
across the inputs (``docs/DESIGN.md`` §6, reduced space). Torch-free; tested against
``torch.func``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from surrogate.errors import InvalidConfig
from surrogate.network.arrays import MLPArrays


def _activation_derivatives(name: str, a: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``σ(a), σ'(a), σ''(a)`` elementwise."""
    if name == "silu":
        s = 0.5 * (1.0 + np.tanh(0.5 * a))  # the logistic function, without overflow
        return a * s, s * (1 + a * (1 - s)), s * (1 - s) * (2 + a * (1 - 2 * s))
    if name == "tanh":
        t = np.tanh(a)
        return t, 1 - t * t, -2 * t * (1 - t * t)
    if name == "softplus":  # torch's: linear above 20
        s = 0.5 * (1.0 + np.tanh(0.5 * np.minimum(a, 20)))
        lin = a > 20
        value = np.where(lin, a, np.log1p(np.exp(np.minimum(a, 20))))
        return value, np.where(lin, 1.0, s), np.where(lin, 0.0, s * (1 - s))
    raise InvalidConfig(f"unsupported activation {name!r}")


@dataclass(frozen=True)
class Derivatives:
    """Of ``ρ̂`` at each row of ``X``: values (K,), gradients (K, n), Hessians (K, n, n)."""

    value: np.ndarray
    gradient: np.ndarray
    hessian: np.ndarray | None


def mlp_derivatives(arrays: MLPArrays, X: np.ndarray, hessian: bool = True) -> Derivatives:
    """Value, gradient and (if asked) Hessian of ``ρ̂`` with respect to the raw features ``X`` (K × n)."""
    X = np.atleast_2d(np.asarray(X, float))
    K = X.shape[0]
    h = (X - arrays.x_mean) / arrays.x_std
    *hidden, (w_out, b_out) = list(zip(arrays.weights, arrays.biases, strict=True))
    pre, slopes, curves = [], [], []
    for W, b in hidden:
        a = h @ W.T + b
        h, d1, d2 = _activation_derivatives(arrays.config.activation, a)
        pre.append(a)
        slopes.append(d1)
        curves.append(d2)
    value = arrays.y_mean + arrays.y_std * (h @ w_out.T + b_out)[:, 0]
    deltas = [None] * len(hidden)  # ∂y/∂h_l
    delta = np.broadcast_to(w_out[0], (K, w_out.shape[1]))
    for layer in range(len(hidden) - 1, -1, -1):
        deltas[layer] = delta
        delta = (delta * slopes[layer]) @ hidden[layer][0]  # ∂y/∂h_{l−1} (the last: ∂y/∂z)
    scale = arrays.y_std / arrays.x_std
    gradient = delta * scale
    if not hessian:
        return Derivatives(value, gradient, None)
    n = X.shape[1]
    H = np.zeros((K, n, n))
    J = None  # ∂a_l/∂z for every input: (K, width, n); the first layer's is W_1 for all
    for layer, (W, _) in enumerate(hidden):
        c = curves[layer] * deltas[layer]  # (K, width)
        if J is None:
            H += np.matmul(np.ascontiguousarray(W.T[None] * c[:, None, :]), W)  # (K, n, w) @ (w, n)
            J = np.ascontiguousarray(W[None] * slopes[layer][:, :, None])  # diag(σ'(a_1)) W_1
        else:
            J = np.matmul(W, J)  # a_l = W_l h_{l−1}: (w, w') @ (K, w', n)
            H += np.matmul(np.ascontiguousarray(np.transpose(J, (0, 2, 1)) * c[:, None, :]), J)
            J = J * slopes[layer][:, :, None]
    return Derivatives(value, gradient, H * (arrays.y_std / np.outer(arrays.x_std, arrays.x_std)))
