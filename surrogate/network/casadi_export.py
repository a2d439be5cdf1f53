"""Every symbolic (CasADi) form of the surrogate, built from :class:`~surrogate.network.arrays.MLPArrays`.

- nested: ``ρ̂(x)`` as one SX expression (:func:`mlp_expression`, :func:`mlp_function`);
- lifted: each hidden layer's pre-activations are NLP variables ``Z_l`` tied by equalities
  (:func:`lifted_mlp`), the form the ``suf-surrogate`` objective uses (``docs/DESIGN.md`` §6).

No Python callback: exact gradients and Hessians come from CasADi's AD. The tests compare
them with ``torch.func`` (values, gradients, Hessians).
"""

from __future__ import annotations

import casadi as ca

from surrogate.errors import InvalidConfig
from surrogate.network.arrays import ACTIVATIONS, MLPArrays


def activation(name: str, z):
    """The smooth activation ``name`` applied elementwise to a CasADi expression."""
    if name == "silu":
        return 0.5 * z * (1 + ca.tanh(0.5 * z))  # z·sigmoid(z), without exp overflow in its derivatives
    if name == "tanh":
        return ca.tanh(z)
    if name == "softplus":  # torch's: log(1 + e^z), linear above z = 20
        return ca.if_else(z > 20, z, ca.log1p(ca.exp(z)))
    raise InvalidConfig(f"unsupported activation {name!r}; use {ACTIVATIONS}")


def mlp_expression(arrays: MLPArrays, x):
    """``ρ̂(x)`` as a nested CasADi expression of the (column) input ``x``."""
    h = (x - ca.DM(arrays.x_mean)) / ca.DM(arrays.x_std)
    last = len(arrays.weights) - 1
    for i, (W, b) in enumerate(zip(arrays.weights, arrays.biases)):
        h = ca.DM(W) @ h + ca.DM(b)
        if i < last:
            h = activation(arrays.config.activation, h)
    return arrays.y_mean + arrays.y_std * h


def mlp_function(arrays: MLPArrays, name: str = "suf_surrogate") -> ca.Function:
    """A named SX ``casadi.Function`` ``x ↦ ρ̂(x)``."""
    x = ca.SX.sym("x", arrays.config.in_dim)
    return ca.Function(name, [x], [mlp_expression(arrays, x)], ["x"], ["rho"])


def hidden_widths(arrays: MLPArrays) -> list[int]:
    """Width of each hidden layer (the row count of each lifted variable ``Z_l``)."""
    return [W.shape[0] for W in arrays.weights[:-1]]


def lifted_mlp(arrays: MLPArrays, X, Z: list):
    """The lifted network on the feature columns ``X`` (n × K) with layer variables ``Z``.

    Returns ``(ρ̂ row 1 × K, residuals, nested)``: ``residuals[l] = Z_l − (W_l σ(Z_{l−1}) + b_l)``
    must be 0 (at a feasible point ``ρ̂`` is then exactly the network), and ``nested[l]`` is
    layer ``l``'s pre-activation as a function of ``X`` alone (the consistent value of ``Z_l``).
    The Hessian of the layers stays diagonal, where the nested network's is dense.
    """
    K = X.shape[1]
    ones = ca.DM.ones(1, K)
    lifted = nested = (X - ca.DM(arrays.x_mean) @ ones) / (ca.DM(arrays.x_std) @ ones)
    residuals, values = [], []
    *hidden, (W_out, b_out) = list(zip(arrays.weights, arrays.biases))
    if len(Z) != len(hidden):
        raise InvalidConfig(f"the network has {len(hidden)} hidden layers, got {len(Z)} layer variables")
    act = arrays.config.activation
    for (W, b), Z_l in zip(hidden, Z):
        residuals.append(Z_l - (ca.DM(W) @ lifted + ca.DM(b) @ ones))
        nested_z = ca.DM(W) @ nested + ca.DM(b) @ ones
        values.append(nested_z)
        lifted, nested = activation(act, Z_l), activation(act, nested_z)
    rho = arrays.y_mean + arrays.y_std * (ca.DM(W_out) @ lifted + ca.DM(b_out) @ ones)
    return rho, residuals, values
