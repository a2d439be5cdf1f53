"""The planning cost as one CasADi MX function whose weights are an input, ready for C code generation.

:func:`planning_function` builds ``x, p ↦ c(x), ∇c(x), ∇²c(x)`` for the planning cost of
:class:`~surrogate.planning.PlanningCost` (``docs/DESIGN.md`` §7: ensemble mean − κ · smoothed
spread − β · max(0, d − r)²) with the explicit formulas of :mod:`surrogate.network.explicit`
(forward pass, backward deltas, ``∇² = Σ_l J_lᵀ diag(σ''(a_l) ⊙ δ_l) J_l``; §6, reduced space).
The layers are matrix products (``ca.mtimes``) of blocks reshaped out of the parameter column
``p``, so the graph has a few nodes per layer whatever the widths, and CasADi differentiates
nothing. What is structural (widths, activations, number of members, whether κ > 0, whether the
trust region is on) shapes the function; every number (weights, biases, normalisation, κ, β,
the trust region's mean, precision and radius) is in ``p`` (:func:`planning_parameters`). Two
costs of equal :func:`architecture_key` share one function, hence one compiled library.

:func:`knot_cost_function` chains it with a knot's features (the SX feature function of
:meth:`~surrogate.cost.SurrogateCost.feature_function`) as the reduced cost does numerically.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import casadi as ca
import numpy as np

from surrogate.errors import InvalidConfig
from surrogate.network.arrays import ACTIVATIONS, MLPArrays
from surrogate.planning import STD_SMOOTHING, PlanningCost

LAYOUT_VERSION = 1
"""Bumped whenever the order of ``p`` or the formulas change (part of :func:`architecture_key`)."""

BLAS = ("reference", "classic", "blasfeo")
"""CasADi's kernels for a dense matrix product (``ca.mtimes(x, y, blas)``)."""

_FUNCTIONS: dict[tuple[str, bool, str], ca.Function] = {}


def _structure(cost: PlanningCost) -> dict:
    """Everything the function's graph depends on, as JSON-ready plain values."""
    members = [{"activation": a.config.activation, "shapes": [list(W.shape) for W in a.weights]}
               for a in cost.members]  # fmt: skip
    dims = {m["shapes"][0][1] for m in members}
    if len(dims) != 1 or any(m["shapes"][-1][0] != 1 for m in members):
        raise InvalidConfig(f"the members must share one input size and have one output, got {members}")
    return {"layout": LAYOUT_VERSION, "in_dim": dims.pop(), "members": members,
            "spread": cost.kappa > 0, "trust": cost.trust_weight > 0}  # fmt: skip


def architecture_key(cost: PlanningCost) -> str:
    """A short stable name of the structure: equal keys, one :func:`planning_function` for both costs."""
    s = _structure(cost)
    digest = hashlib.sha256(json.dumps(s, sort_keys=True).encode()).hexdigest()[:16]
    return f"planning{len(s['members'])}x{s['in_dim']}-{digest}"


def _member_parameters(a: MLPArrays) -> list[np.ndarray]:
    """One network's numbers in the order :func:`_member` reads them (matrices column-major)."""
    out = []
    for W, b in zip(a.weights, a.biases, strict=True):
        out += [np.asarray(W, float).ravel(order="F"), np.asarray(b, float).ravel()]
    return [*out, np.asarray(a.x_mean, float).ravel(), np.asarray(a.x_std, float).ravel(),
            np.array([a.y_mean, a.y_std], float)]  # fmt: skip


def planning_parameters(cost: PlanningCost) -> np.ndarray:
    """The column ``p`` of :func:`planning_function` for ``cost``: members, then κ, then β and the region."""
    parts = [v for a in cost.members for v in _member_parameters(a)]
    if cost.kappa > 0:
        parts.append(np.array([cost.kappa]))
    if cost.trust_weight > 0:
        t = cost.trust
        parts += [np.array([cost.trust_weight]), t.mean.ravel(), t.precision.ravel(order="F"),
                  np.array([t.radius])]  # fmt: skip
    return np.concatenate(parts)


class _Reader:
    """Consecutive blocks of the parameter column, each reshaped (column-major) to its matrix."""

    def __init__(self, p: ca.MX):
        self.p, self.at = p, 0

    def take(self, rows: int, cols: int = 1) -> ca.MX:
        block = ca.reshape(self.p[self.at : self.at + rows * cols], rows, cols)
        self.at += rows * cols
        return block


def activation_derivatives(name: str, a: ca.MX) -> tuple[ca.MX, ca.MX, ca.MX]:
    """``σ(a), σ'(a), σ''(a)`` elementwise, as :mod:`surrogate.network.explicit` computes them."""
    if name == "silu":
        s = 0.5 * (1 + ca.tanh(0.5 * a))  # the logistic function, without overflow
        return a * s, s * (1 + a * (1 - s)), s * (1 - s) * (2 + a * (1 - 2 * s))
    if name == "tanh":
        t = ca.tanh(a)
        return t, 1 - t * t, -2 * t * (1 - t * t)
    if name == "softplus":  # torch's: linear above 20
        capped = ca.fmin(a, 20)
        s = 0.5 * (1 + ca.tanh(0.5 * capped))
        linear = a > 20
        return (ca.if_else(linear, a, ca.log1p(ca.exp(capped))), ca.if_else(linear, 1, s),
                ca.if_else(linear, 0, s * (1 - s)))  # fmt: skip
    raise InvalidConfig(f"unsupported activation {name!r}; use {ACTIVATIONS}")


def _rows(c: ca.MX, M: ca.MX) -> ca.MX:
    """``diag(c) M``: row ``i`` of ``M`` scaled by ``c_i``."""
    return M * ca.repmat(c, 1, M.shape[1])


def _member(read: _Reader, member: dict, x: ca.MX, hessian: bool, blas: str):
    """Value, gradient and (if asked) Hessian of one network ``ρ̂`` at the raw features ``x``."""
    layers = [(read.take(r, c), read.take(r)) for r, c in member["shapes"]]
    n = x.shape[0]
    x_mean, x_std, y = read.take(n), read.take(n), read.take(2)
    y_mean, y_std = y[0], y[1]
    *hidden, (w_out, b_out) = layers
    h, slopes, curves = (x - x_mean) / x_std, [], []
    for W, b in hidden:
        h, d1, d2 = activation_derivatives(member["activation"], ca.mtimes(W, h, blas) + b)
        slopes.append(d1)
        curves.append(d2)
    value = y_mean + y_std * (ca.mtimes(w_out, h) + b_out)
    deltas, delta = [None] * len(hidden), w_out.T  # δ_l = ∂y/∂h_l
    for layer in range(len(hidden) - 1, -1, -1):
        deltas[layer] = delta
        delta = ca.mtimes(hidden[layer][0].T, delta * slopes[layer], blas)  # the last: ∂y/∂z
    gradient = delta * (y_std / x_std)
    if not hessian:
        return value, gradient, None
    H, J = 0, None  # J = ∂a_l/∂z: the first layer's is W_1
    for layer, (W, _) in enumerate(hidden):
        c = curves[layer] * deltas[layer]
        J = W if J is None else ca.mtimes(W, J, blas)
        H = H + ca.mtimes(J.T, _rows(c, J), blas)
        J = _rows(slopes[layer], J)
    return value, gradient, H * (y_std * ca.mtimes(1 / x_std, (1 / x_std).T))


def _spread(read: _Reader, parts: list, value, grad, hess):
    """Subtract ``κ (√(var + ε²) − ε)`` of the members' values and its derivatives."""
    kappa, n, eps = read.take(1), len(parts), STD_SMOOTHING
    dev = [v - value for v, _, _ in parts]
    dgrad = [g - grad for _, g, _ in parts]
    s = ca.sqrt(sum(d * d for d in dev) / n + eps**2)
    g_s = sum(d * g for d, g in zip(dev, dgrad)) / (n * s)
    value, grad = value - kappa * (s - eps), grad - kappa * g_s
    if hess is not None:
        h_var = sum(ca.mtimes(g, g.T) + d * H for d, g, (_, _, H) in zip(dev, dgrad, parts)) / n
        hess = hess - kappa * (h_var - ca.mtimes(g_s, g_s.T)) / s
    return value, grad, hess


def _trust_penalty(read: _Reader, x: ca.MX, value, grad, hess):
    """Subtract ``β max(0, d − r)²`` and its derivatives (``d`` the Mahalanobis distance)."""
    n = x.shape[0]
    beta, mean, P, radius = read.take(1), read.take(n), read.take(n, n), read.take(1)
    D = x - mean
    PD = ca.mtimes(P.T, D)  # (Dᵀ P)ᵀ, as the NumPy form's row product
    d = ca.sqrt(ca.fmax(ca.dot(D, PD), 1e-300))
    excess = ca.fmax(d - radius, 0)
    g_d = PD / d  # ∂d/∂x
    value, grad = value - beta * excess**2, grad - 2 * beta * excess * g_d
    if hess is not None:
        outer = ca.mtimes(g_d, g_d.T)
        h_d = (P - outer) / d
        hess = hess - 2 * beta * ((excess > 0) * outer + excess * h_d)
    return value, grad, hess


def _build(structure: dict, n_p: int, hessian: bool, blas: str) -> ca.Function:
    """The function of :func:`planning_function` for ``structure`` and ``n_p`` parameters."""
    x, p = ca.MX.sym("x", structure["in_dim"]), ca.MX.sym("p", n_p)
    read = _Reader(p)
    parts = [_member(read, m, x, hessian, blas) for m in structure["members"]]
    k = len(parts)
    value = sum(v for v, _, _ in parts) / k
    grad = sum(g for _, g, _ in parts) / k
    hess = sum(H for _, _, H in parts) / k if hessian else None
    if structure["spread"]:
        value, grad, hess = _spread(read, parts, value, grad, hess)
    if structure["trust"]:
        value, grad, hess = _trust_penalty(read, x, value, grad, hess)
    if read.at != n_p:
        raise AssertionError(f"the layout reads {read.at} of {n_p} parameters")
    outputs, names = [value, grad], ["value", "gradient"]
    if hessian:
        outputs, names = [*outputs, ca.densify(hess)], [*names, "hessian"]
    return ca.Function("planning_cost", [x, p], outputs, ["x", "p"], names)


def planning_function(cost: PlanningCost, hessian: bool = True, blas: str = "reference") -> ca.Function:
    """``planning_cost(x, p) ↦ (value 1×1, gradient n×1[, hessian n×n dense])`` of ``cost``'s architecture.

    ``x`` is the raw feature column and ``p`` :func:`planning_parameters` of any cost of the same
    :func:`architecture_key`; the same (cached) ``Function`` object serves all of them (keep ``p``
    an input, e.g. an NLP parameter: a constant ``p`` would be written into the generated C). With
    ``hessian=False`` the function has the first two outputs only. ``blas`` is CasADi's kernel for
    the network's matrix products (:data:`BLAS`): ``reference``, its triple loop; ``classic``
    (``dgemm_``) or ``blasfeo``, whose generated C must be linked with that library
    (:func:`blas_link_flags`).
    """
    if blas not in BLAS:
        raise InvalidConfig(f"unknown matrix-product kernel {blas!r}; use one of {BLAS}")
    key = (architecture_key(cost), hessian, blas)
    if key not in _FUNCTIONS:
        _FUNCTIONS[key] = _build(_structure(cost), planning_parameters(cost).size, hessian, blas)
    return _FUNCTIONS[key]


def knot_cost_function(cost: PlanningCost, features: ca.Function, blas: str = "reference") -> ca.Function:
    """``knot_cost(q, tau, lam, mask, normals, mu, p, w) ↦ (c, grad, hess)`` of one knot, scaled by ``w``.

    ``features`` maps ``(q, τ, λ, stance mask, normals, μ)`` to the feature column φ (SX, as
    :meth:`~surrogate.cost.SurrogateCost.feature_function`); with ``z = (q, τ, λ)``, ``c = w c(φ)``,
    ``grad = w J_φᵀ ∇c`` and ``hess = w (J_φᵀ ∇²c J_φ + ∇²_z(∇cᵀ φ))``, the chain rule of
    :class:`~trajopt.transcription.reduced_cost.ReducedCost` (``docs/DESIGN.md`` §6). ``w`` is a
    scalar weight (e.g. the objective's scale times IPOPT's ``lam_f``); ``p`` is
    :func:`planning_parameters`; ``blas`` as in :func:`planning_function`. The feature derivatives
    are SX functions called from the MX graph.
    """
    args = features.sx_in()
    z = ca.vertcat(*args[:3])
    phi = features(*args)
    g = ca.SX.sym("g", phi.shape[0])
    first = ca.Function("knot_features", args, [phi, ca.jacobian(phi, z)])
    curvature = ca.Function("knot_feature_curvature", [*args, g], [ca.hessian(ca.dot(g, phi), z)[0]])
    names = ["q", "tau", "lam", "mask", "normals", "mu"]
    inputs = [ca.MX.sym(name, a.shape[0], a.shape[1]) for name, a in zip(names, args, strict=True)]
    p, w = ca.MX.sym("p", planning_parameters(cost).size), ca.MX.sym("w")
    phi_m, J = first(*inputs)
    value, gradient, hess = planning_function(cost, blas=blas)(phi_m, p)
    J = ca.densify(J)  # the dense kernels (BLAS) take dense operands only
    chained = ca.mtimes(ca.mtimes(J.T, hess, blas), J, blas)  # J_φᵀ ∇²c J_φ
    outputs = [w * value, w * ca.mtimes(J.T, gradient), w * (chained + curvature(*inputs, gradient))]
    return ca.Function("knot_cost", [*inputs, p, w], outputs, [*names, "p", "w"], ["c", "grad", "hess"])


def blas_link_flags(blas: str) -> list[str]:
    """Linker flags for C generated with ``blas``: the libraries shipped beside CasADi's own."""
    folder = str(Path(ca.__file__).parent)
    library = {"reference": None, "classic": "libcasadi-tp-openblas.so", "blasfeo": "libblasfeo.so"}[blas]
    return [] if library is None else [f"-L{folder}", f"-l:{library}", f"-Wl,-rpath,{folder}"]
