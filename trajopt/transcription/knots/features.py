"""The surrogate's features at every knot as a knot function: compiled with the plan's others.

Same interface as :class:`~trajopt.transcription.reduced_cost.KnotFeatures` (values,
Jacobians, second-order term of every knot), from one
:class:`~trajopt.transcription.knots.function.KnotFunction` of ``z = (q, τ, λ)`` with the
stance mask, normals and μ as its constants. Its key hashes the serialized feature function,
so a checkpoint with other features never reuses another's library (``docs/DESIGN.md`` §4.3).
"""

from __future__ import annotations

import hashlib

import casadi as ca
import numpy as np

from trajopt.transcription.knots.store import KnotFunctions


class CompiledKnotFeatures:
    """Features of every knot, their Jacobian and their curvature, from the plan's store."""

    def __init__(
        self, surrogate, masks: np.ndarray, normals: np.ndarray, mu: float, functions: KnotFunctions
    ):
        features = surrogate.feature_function()
        q, tau, lam = features.sx_in()[:3]
        digest = hashlib.sha256(features.serialize().encode()).hexdigest()
        self._store = functions
        self._function = functions.get("features", {"features": digest}, lambda: features, constants=3)
        self.K = masks.shape[0]
        self.sizes = (q.shape[0], tau.shape[0], lam.shape[0])
        self.m = sum(self.sizes)
        self._C = ca.DM(
            np.vstack([masks.T, np.tile(normals.reshape(-1, 1), (1, self.K)), np.full((1, self.K), mu)])
        )

    def split(self, V: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``Q, T, L`` (column per knot) out of the stacked vector ``V``."""
        nq, nj, nl = self.sizes
        K = self.K
        return (V[: nq * K].reshape(K, nq).T, V[nq * K : (nq + nj) * K].reshape(K, nj).T,
                V[(nq + nj) * K :].reshape(K, nl).T)  # fmt: skip

    def _Z(self, V) -> np.ndarray:
        return np.vstack(self.split(V))

    def _current(self):
        return self._store.current(self._function)

    def values(self, V):
        """(n, K) features of every knot."""
        return np.array(self._current().value.map(self.K)(self._Z(V), self._C))

    def jacobians(self, V):
        """(K, n, m) Jacobians ``∂φ_k/∂(q_k, τ_k, λ_k)``."""
        f = self._current()
        _, nz = f.jacobian.map(self.K)(self._Z(V), self._C)
        p = f.jacobian_pattern
        J = np.zeros((self.K, f.n_out, self.m))
        J[:, p.rows, p.cols] = np.array(nz).T
        return J

    def curvature(self, V, W):
        """(K, m, m) ``∇²(w_kᵀ φ_k)`` for the weights ``W`` (n, K)."""
        f = self._current()
        nz = np.array(f.hessian.map(self.K)(self._Z(V), self._C, W)).T
        p = f.hessian_pattern
        H = np.zeros((self.K, self.m, self.m))
        H[:, p.rows, p.cols] = nz
        H[:, p.cols, p.rows] = nz
        return H
