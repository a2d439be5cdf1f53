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
    concave_in: tuple[int, ...] = ()
    """Inputs in which ``ρ̂`` is concave by construction (the torques and forces; DESIGN §7.2);
    empty: no constraint. Needs softplus, which is convex and increasing."""
    context: int = 0
    """With ``concave_in``: the first ``context`` units of every hidden layer see the other
    inputs only; the rest are convex in the ``concave_in`` inputs (:func:`weight_signs`)."""

    def __post_init__(self) -> None:
        if self.activation not in ACTIVATIONS:
            raise InvalidConfig(
                f"activation {self.activation!r} is not smooth or not supported; use {ACTIVATIONS}"
            )
        if self.in_dim < 1 or not self.hidden or min(self.hidden) < 1:
            raise InvalidConfig("in_dim and every hidden width must be >= 1")
        if not self.concave_in:
            if self.context:
                raise InvalidConfig("context units need concave_in inputs")
            return
        if self.activation != "softplus":
            raise InvalidConfig(f"a network concave in some inputs needs softplus, not {self.activation!r}")
        if len(set(self.concave_in)) != len(self.concave_in) or not all(
            0 <= i < self.in_dim for i in self.concave_in
        ):
            raise InvalidConfig(f"concave_in must list distinct inputs in 0…{self.in_dim - 1}")
        if len(self.concave_in) == self.in_dim or not 0 < self.context < min(self.hidden):
            raise InvalidConfig(
                f"a partially concave network needs other inputs and 0 < context < {min(self.hidden)} "
                f"units per layer, got {len(self.concave_in)} of {self.in_dim} inputs, context {self.context}"
            )


def weight_signs(config: MLPConfig) -> list[np.ndarray]:
    """Allowed sign of every weight of a network concave in ``config.concave_in``.

    One array per layer, shaped as its weight matrix: 0 the weight must be zero, +1 it must
    be ≥ 0, −1 it must be ≤ 0, and NaN free. Hidden layer ``l`` has context units ``C`` (the
    first ``config.context``) and convex units ``V``:

    - the first layer's ``C`` rows ignore the ``concave_in`` inputs, so ``C`` units do not
      depend on them, and ``V`` units are softplus of affine functions of them: convex;
    - later layers: ``C`` rows ignore ``V`` units; ``V`` rows weigh ``V`` units by ≥ 0
      (a softplus of a non-negative sum of convex functions is convex) and ``C`` units freely;
    - the output weighs ``V`` units by ≤ 0: ``ρ̂`` is concave in those inputs.

    The input and output standardisations are affine with positive scales and keep this.
    Every entry is free when ``concave_in`` is empty.
    """
    widths = [config.in_dim, *config.hidden, 1]
    signs = [np.full((widths[i + 1], widths[i]), np.nan) for i in range(len(widths) - 1)]
    if not config.concave_in:
        return signs
    c = config.context
    signs[0][:c, list(config.concave_in)] = 0.0
    for W in signs[1:-1]:
        W[:c, c:] = 0.0
        W[c:, c:] = 1.0
    signs[-1][:, c:] = -1.0
    return signs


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

    Member ``i``'s input normalisation is folded into its first layer (``W₁ᵢ/σᵢ``,
    ``b₁ᵢ − W₁ᵢμᵢ/σᵢ``), whose rows are stacked; the later hidden layers are batched per
    member, and the output layer carries each member's output scale divided by the count.
    So ``mean(x)`` is ``mean_i mlp_numpy(member_i, x)``, the ensemble's prediction, with
    one product per layer.
    """

    activation: str
    first: tuple[np.ndarray, np.ndarray]
    """(members·H₁, in) weights and (members·H₁,) biases."""
    hidden: tuple[tuple[np.ndarray, np.ndarray], ...]
    """Per later hidden layer: (members, out, in) weights and (members, out) biases."""
    output: tuple[np.ndarray, float]
    """(members·H_last,) weights and the bias of the mean."""

    @classmethod
    def of(cls, members) -> StackedEnsemble:
        """Fold ``members`` (:class:`MLPArrays` of equal configs)."""
        configs = {(m.config.in_dim, tuple(m.config.hidden), m.config.activation) for m in members}
        if len(configs) != 1:
            raise InvalidConfig(f"folded members must share one architecture, got {sorted(configs)}")
        n = len(members)
        scaled = [m.weights[0] / m.x_std for m in members]
        first = (
            np.vstack(scaled),
            np.concatenate([m.biases[0] - W @ m.x_mean for m, W in zip(members, scaled)]),
        )
        hidden = tuple((np.stack([m.weights[k] for m in members]), np.stack([m.biases[k] for m in members]))
                       for k in range(1, len(members[0].weights) - 1))  # fmt: skip
        out_w = np.concatenate([m.y_std * m.weights[-1][0] for m in members]) / n
        out_b = float(np.mean([m.y_mean + m.y_std * m.biases[-1][0] for m in members]))
        return cls(members[0].config.activation, first, hidden, (out_w, out_b))

    def mean(self, x: np.ndarray) -> float:
        """The members' mean ``ρ̂`` of one feature vector."""
        W, b = self.first
        h = activation_numpy(self.activation, W @ np.asarray(x, float) + b)
        for W, b in self.hidden:
            h = h.reshape(W.shape[0], -1, 1)
            h = activation_numpy(self.activation, np.matmul(W, h)[:, :, 0] + b)
        return float(self.output[0] @ h.ravel() + self.output[1])
