"""What the planner maximises at a knot: a pessimistic ensemble estimate inside a trust region.

``c(x) = mean_i ρ̂_i(x) − κ · std_i ρ̂_i(x) − β · max(0, d(x) − r)²`` (``docs/DESIGN.md`` §7):

- the ensemble of K networks trained from different seeds (``std`` is their spread, the
  population standard deviation, smoothed as ``√(var + ε²) − ε``: zero where they agree,
  the standard deviation where they differ by much more than ε, and curvature at most ~1/ε);
- ``d(x)`` the Mahalanobis distance of the feature row to the training rows (their mean
  and a ridge-regularised covariance), ``r`` a quantile of the training rows' distances.

Value, gradient and exact Hessian for many rows at once, in NumPy; torch-free.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from surrogate.errors import CheckpointError, InvalidConfig
from surrogate.network.arrays import MLPArrays
from surrogate.network.explicit import Derivatives, mlp_derivatives

STD_SMOOTHING = 1.0
"""[N] ε of ``√(var + ε²) − ε``: the spread's curvature is ``~|∇ρ̂_i − ∇ρ̂_j|²/ε`` where the
members agree, so ε is large enough to keep it bounded (why: ``bench/NOTES.md`` §learn)."""


@dataclass(frozen=True)
class TrustRegion:
    """Mahalanobis distance to the training features: ``d² = (x − m)ᵀ P (x − m)``."""

    mean: np.ndarray
    precision: np.ndarray
    """Inverse of the ridge-regularised covariance of the training rows' features."""
    radius: float
    """``r``: the chosen quantile of the training rows' distances."""
    quantile: float

    def distance(self, X: np.ndarray) -> np.ndarray:
        """``d(x)`` of every row of ``X``."""
        D = np.atleast_2d(X) - self.mean
        return np.sqrt(np.maximum(np.einsum("kn,nm,km->k", D, self.precision, D), 0.0))

    def as_lists(self) -> dict:
        """JSON-ready form (stored in the checkpoint)."""
        return {"mean": self.mean.tolist(), "precision": self.precision.tolist(), "radius": self.radius,
                "quantile": self.quantile}  # fmt: skip

    @classmethod
    def from_lists(cls, raw: dict) -> TrustRegion:
        """Inverse of :meth:`as_lists`; :class:`CheckpointError` unless finite, square and ``radius > 0``."""
        region = cls(np.asarray(raw["mean"], float), np.asarray(raw["precision"], float),
                     float(raw["radius"]), float(raw["quantile"]))  # fmt: skip
        region.check()
        return region

    def check(self) -> None:
        """:class:`CheckpointError` unless the arrays are finite and of matching shapes, ``radius > 0``."""
        n = self.mean.size
        problems = []
        if self.mean.ndim != 1 or self.precision.shape != (n, n):
            problems.append(f"mean {self.mean.shape} and precision {self.precision.shape} do not match")
        if not (np.isfinite(self.mean).all() and np.isfinite(self.precision).all()):
            problems.append("non-finite mean or precision")
        if not (np.isfinite(self.radius) and self.radius > 0):
            problems.append(f"radius {self.radius} is not finite and > 0")
        if not 0 < self.quantile <= 1:
            problems.append(f"quantile {self.quantile} is not in (0, 1]")
        if problems:
            raise CheckpointError("corrupt trust region: " + "; ".join(problems))


def fit_trust_region(X: np.ndarray, quantile: float = 0.99, ridge: float = 1e-3) -> TrustRegion:
    """The trust region of training rows ``X``: ridge ``ridge · diag(Σ)`` (plus 1e-12) keeps ``P`` finite."""
    if not 0 < quantile <= 1:
        raise InvalidConfig(f"trust-region quantile must be in (0, 1], got {quantile}")
    X = np.asarray(X, float)
    mean = X.mean(0)
    cov = np.cov(X, rowvar=False).reshape(X.shape[1], X.shape[1])
    cov = cov + np.diag(ridge * np.diag(cov) + 1e-12)
    precision = np.linalg.inv(cov)
    precision = 0.5 * (precision + precision.T)
    region = TrustRegion(mean, precision, 0.0, quantile)
    radius = float(np.quantile(region.distance(X), quantile))
    return TrustRegion(mean, precision, radius, quantile)


@dataclass(frozen=True)
class PlanningCost:
    """The per-knot cost the planner maximises; see the module docstring."""

    members: tuple[MLPArrays, ...]
    kappa: float = 0.0
    """Weight of the ensemble spread (0: the mean)."""
    trust: TrustRegion | None = None
    trust_weight: float = 0.0
    """``β`` [N per unit of distance²] (0: no trust region)."""

    def __post_init__(self) -> None:
        if not self.members:
            raise InvalidConfig("a planning cost needs at least one network")
        if self.kappa < 0 or self.trust_weight < 0:
            raise InvalidConfig(f"kappa and trust_weight must be >= 0, got {self.kappa}, {self.trust_weight}")
        if self.kappa > 0 and len(self.members) < 2:
            raise InvalidConfig("kappa > 0 needs an ensemble (a checkpoint trained with --members K >= 2)")
        if self.trust_weight > 0 and self.trust is None:
            raise InvalidConfig("trust_weight > 0 needs a checkpoint with a trust region")

    def mean(self, X: np.ndarray) -> np.ndarray:
        """The ensemble's estimate ``mean_i ρ̂_i`` (what is reported as the network's prediction)."""
        from surrogate.network.arrays import mlp_numpy

        return np.mean([mlp_numpy(a, X) for a in self.members], axis=0)

    def derivatives(self, X: np.ndarray, hessian: bool = True) -> Derivatives:
        """Value, gradient and (if asked) Hessian of ``c`` at every row of ``X``."""
        X = np.atleast_2d(np.asarray(X, float))
        parts = [mlp_derivatives(a, X, hessian) for a in self.members]
        n = len(parts)
        value = sum(p.value for p in parts) / n
        grad = sum(p.gradient for p in parts) / n
        hess = sum(p.hessian for p in parts) / n if hessian else None
        if self.kappa > 0:
            dev = [p.value - value for p in parts]
            dgrad = [p.gradient - grad for p in parts]
            s = np.sqrt(sum(d * d for d in dev) / n + STD_SMOOTHING**2)
            g_s = sum(d[:, None] * g for d, g in zip(dev, dgrad)) / (n * s[:, None])
            value = value - self.kappa * (s - STD_SMOOTHING)
            grad = grad - self.kappa * g_s
            if hessian:
                h_var = sum(np.einsum("ki,kj->kij", g, g) + d[:, None, None] * p.hessian
                            for d, g, p in zip(dev, dgrad, parts)) / n  # fmt: skip
                h_s = (h_var - np.einsum("ki,kj->kij", g_s, g_s)) / s[:, None, None]
                hess = hess - self.kappa * h_s
        if self.trust_weight > 0:
            value, grad, hess = self._trust_penalty(X, value, grad, hess)
        return Derivatives(value, grad, hess)

    def _trust_penalty(self, X, value, grad, hess):
        """Subtract ``β max(0, d − r)²`` and its derivatives (``d`` the Mahalanobis distance)."""
        t = self.trust
        D = X - t.mean
        PD = D @ t.precision
        d = np.sqrt(np.maximum(np.einsum("kn,kn->k", D, PD), 1e-300))
        excess = np.maximum(d - t.radius, 0.0)
        beta = self.trust_weight
        value = value - beta * excess**2
        g_d = PD / d[:, None]  # ∂d/∂x
        grad = grad - (2 * beta * excess)[:, None] * g_d
        if hess is not None:
            h_d = (t.precision[None] - np.einsum("ki,kj->kij", g_d, g_d)) / d[:, None, None]
            outside = (excess > 0).astype(float)
            hess = hess - 2 * beta * (outside[:, None, None] * np.einsum("ki,kj->kij", g_d, g_d)
                                      + excess[:, None, None] * h_d)  # fmt: skip
        return value, grad, hess
