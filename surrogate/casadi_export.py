"""The surrogate as a native CasADi SX expression (no Python callback), for IPOPT.

Built from :class:`~surrogate.mlp.MLPArrays` only, so exact gradients and Hessians come
from CasADi's AD. Tested against ``torch.func`` (values, gradients, Hessians).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from surrogate.mlp import MLPArrays


def activation(name: str, z):
    """The smooth activation ``name`` applied elementwise to a CasADi expression."""
    if name == "silu":
        return z / (1 + ca.exp(-z))
    if name == "tanh":
        return ca.tanh(z)
    if name == "softplus":  # torch's: log(1 + e^z), linear above z = 20
        return ca.if_else(z > 20, z, ca.log1p(ca.exp(z)))
    raise ValueError(f"unsupported activation {name!r}")


def mlp_expression(arrays: MLPArrays, x):
    """``ρ̂(x)`` as a CasADi expression of the (column) input ``x``."""
    h = (x - ca.DM(arrays.x_mean)) / ca.DM(arrays.x_std)
    last = len(arrays.weights) - 1
    for i, (W, b) in enumerate(zip(arrays.weights, arrays.biases)):
        h = ca.DM(W) @ h + ca.DM(b)
        if i < last:
            h = activation(arrays.config.activation, h)
    return arrays.y_mean + arrays.y_std * h


def mlp_columns_expression(arrays: MLPArrays, X):
    """``ρ̂`` of every column of ``X`` (n × K), a 1 × K expression of dense matrix operations.

    Meant for MX: one matrix product per layer for all K columns, which CasADi differentiates
    twice far more cheaply than the scalar SX graph of :func:`mlp_expression`.
    """
    K = X.shape[1]
    ones = ca.DM.ones(1, K)
    h = (X - ca.DM(arrays.x_mean) @ ones) / (ca.DM(arrays.x_std) @ ones)
    last = len(arrays.weights) - 1
    for i, (W, b) in enumerate(zip(arrays.weights, arrays.biases)):
        h = ca.DM(W) @ h + ca.DM(b) @ ones
        if i < last:
            h = activation(arrays.config.activation, h)
    return arrays.y_mean + arrays.y_std * h


def mlp_function(arrays: MLPArrays, name: str = "suf_surrogate") -> ca.Function:
    """A named ``casadi.Function`` ``x ↦ ρ̂(x)`` on SX."""
    x = ca.SX.sym("x", arrays.config.in_dim)
    return ca.Function(name, [x], [mlp_expression(arrays, x)], ["x"], ["rho"])


def batch_predict(arrays: MLPArrays, X: np.ndarray) -> np.ndarray:
    """Evaluate the CasADi function on the rows of ``X``."""
    f = mlp_function(arrays).map(X.shape[0])
    return np.array(f(np.asarray(X, float).T)).ravel()
