"""A learned cost in reduced space: ``Σ_k c(q_k, τ_k, λ_k)`` with its exact gradient and Hessian.

``c`` is the surrogate's planning cost (:class:`~surrogate.planning.PlanningCost`: the
ensemble's mean, less ``κ`` times its spread, less the trust-region penalty); ``ρ̂`` below.

No lifted variables: the network is evaluated by NumPy across all knots at once
(:func:`~surrogate.network.explicit.mlp_derivatives`) inside CasADi callbacks, chained with
the features' Jacobian and second derivatives (small SX functions, mapped over the knots).
The NLP receives the value in ``f``, the gradient through ``grad_f`` and the Hessian through
``hess_lag`` (``docs/DESIGN.md`` §6); CasADi differentiates only the rest of the problem.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from surrogate.cost import SurrogateCost


class KnotFeatures:
    """Features of every knot, their Jacobian and their second-order term, as mapped SX functions."""

    def __init__(self, surrogate: SurrogateCost, masks: np.ndarray, normals: np.ndarray, mu: float):
        features = surrogate.feature_function()
        q, tau, lam, mask, nrm, mu_s = features.sx_in()
        v = ca.vertcat(q, tau, lam)
        phi = features(q, tau, lam, mask, nrm, mu_s)
        w = ca.SX.sym("w", phi.shape[0])
        inputs = [q, tau, lam, mask, nrm, mu_s]
        self.K = masks.shape[0]
        self.sizes = (q.shape[0], tau.shape[0], lam.shape[0])
        self._constants = (masks.T, np.tile(normals.reshape(-1, 1), (1, self.K)), np.full((1, self.K), mu))
        self._phi = ca.Function("phi", inputs, [phi]).map(self.K)
        self._jac = ca.Function("phi_jac", inputs, [ca.jacobian(phi, v)]).map(self.K)
        self._hess = ca.Function("phi_hess", [*inputs, w], [ca.hessian(ca.dot(w, phi), v)[0]]).map(self.K)

    def split(self, V: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``Q, T, L`` (column per knot) out of the stacked vector ``V``."""
        nq, nj, nl = self.sizes
        K = self.K
        return (V[: nq * K].reshape(K, nq).T, V[nq * K : (nq + nj) * K].reshape(K, nj).T,
                V[(nq + nj) * K :].reshape(K, nl).T)  # fmt: skip

    def values(self, V):
        """(n, K) features of every knot."""
        return np.array(self._phi(*self.split(V), *self._constants))

    def jacobians(self, V):
        """(K, n, m) Jacobians ``∂φ_k/∂(q_k, τ_k, λ_k)``."""
        J = np.array(self._jac(*self.split(V), *self._constants))
        n = J.shape[0]
        return J.reshape(n, self.K, -1).transpose(1, 0, 2)

    def curvature(self, V, W):
        """(K, m, m) ``∇²(w_kᵀ φ_k)`` for the weights ``W`` (n, K)."""
        H = np.array(self._hess(*self.split(V), *self._constants, W))
        m = H.shape[0]
        return H.reshape(m, self.K, m).transpose(1, 0, 2)


def knot_index(sizes: tuple[int, int, int], K: int, k: int) -> np.ndarray:
    """Entries of knot ``k``'s ``(q, τ, λ)`` in the stacked vector ``V = [vec Q, vec T, vec L]``."""
    nq, nj, nl = sizes
    start = (k * nq, nq * K + k * nj, (nq + nj) * K + k * nl)
    return np.r_[start[0] + np.arange(nq), start[1] + np.arange(nj), start[2] + np.arange(nl)]


class _NetCallback(ca.Callback):
    """One output of the reduced cost at ``V``: ``sum``, ``gradient`` or ``hessian`` (block diagonal)."""

    def __init__(self, name: str, cost: ReducedCost, what: str):
        ca.Callback.__init__(self)
        self.cost, self.what = cost, what
        self.construct(name, {"enable_fd": False})

    def get_n_in(self):
        return 1

    def get_n_out(self):
        return 1

    def get_sparsity_in(self, i):
        return ca.Sparsity.dense(self.cost.n, 1)

    def get_sparsity_out(self, i):
        if self.what == "sum":
            return ca.Sparsity.dense(1, 1)
        if self.what == "gradient":
            return ca.Sparsity.dense(self.cost.n, 1)
        return self.cost.hessian_sparsity

    def has_jacobian(self):
        return self.what == "sum"

    def get_jacobian(self, name, inames, onames, opts):
        """The sum's Jacobian is the gradient callback, transposed (for CasADi's own first-order needs)."""
        V, out = ca.MX.sym("V", self.cost.n), ca.MX.sym("out", 1)
        return ca.Function(name, [V, out], [self.cost.callbacks["gradient"](V).T], inames, onames)

    def eval(self, args):
        V = np.array(args[0]).ravel()
        if self.what == "sum":
            return [self.cost.total(V)]
        if self.what == "gradient":
            return [self.cost.gradient(V)]
        return [ca.DM(self.cost.hessian_sparsity, self.cost.hessian_nonzeros(V))]


class ReducedCost:
    """``Σ_k ρ̂_k`` over knots 0 … K−1 as a function of ``V``, with exact first and second derivatives."""

    def __init__(self, surrogate: SurrogateCost, masks: np.ndarray, normals: np.ndarray, mu: float,
                 functions=None):  # fmt: skip
        """``functions``: the plan's knot functions, to evaluate the features compiled with them."""
        self.surrogate = surrogate
        if functions is None or functions.evaluation == "expanded":
            self.features = KnotFeatures(surrogate, masks, normals, mu)
        else:
            from trajopt.transcription.knots.features import CompiledKnotFeatures

            self.features = CompiledKnotFeatures(surrogate, masks, normals, mu, functions)
        self.K, sizes = self.features.K, self.features.sizes
        self.m = sum(sizes)
        self.n = self.m * self.K
        self.blocks = [knot_index(sizes, self.K, k) for k in range(self.K)]
        rows = np.concatenate([np.repeat(b, self.m) for b in self.blocks])
        cols = np.concatenate([np.tile(b, self.m) for b in self.blocks])
        self.hessian_sparsity = ca.Sparsity.triplet(self.n, self.n, rows.tolist(), cols.tolist())
        self._order = np.lexsort((rows, cols))  # the triplets in CasADi's column-major order
        self._cache: dict = {}
        self.callbacks = {w: _NetCallback(f"surrogate_{w}", self, w) for w in ("sum", "gradient", "hessian")}

    def _at(self, V) -> dict:
        """Features and their Jacobians at ``V``, kept for the next call at the same point."""
        key = V.tobytes()
        if self._cache.get("key") != key:
            self._cache = {"key": key, "X": self.features.values(V).T}
        return self._cache

    def _jacobians(self, V) -> np.ndarray:
        at = self._at(V)
        if "J" not in at:
            at["J"] = self.features.jacobians(V)
        return at["J"]

    def total(self, V) -> float:
        """``Σ_k ρ̂_k``."""
        return float(self.surrogate.planning_cost.derivatives(self._at(V)["X"], hessian=False).value.sum())

    def gradient(self, V) -> np.ndarray:
        """``∂/∂V Σ_k ρ̂_k``."""
        d = self.surrogate.planning_cost.derivatives(self._at(V)["X"], hessian=False)
        g = np.einsum("kn,knm->km", d.gradient, self._jacobians(V))
        out = np.zeros(self.n)
        for k, idx in enumerate(self.blocks):
            out[idx] = g[k]
        return out

    def hessian_blocks(self, V) -> np.ndarray:
        """(K, m, m) Hessian of each ``ρ̂_k`` in its knot's ``(q, τ, λ)``."""
        d = self.surrogate.planning_cost.derivatives(self._at(V)["X"])
        J = self._jacobians(V)
        JtHJ = np.matmul(np.matmul(np.transpose(J, (0, 2, 1)), d.hessian), J)
        return JtHJ + self.features.curvature(V, d.gradient.T)

    def hessian_nonzeros(self, V) -> np.ndarray:
        """The Hessian's nonzeros in the order of :attr:`hessian_sparsity`."""
        return self.hessian_blocks(V).reshape(-1)[self._order]


def reduced_nlp(problem, cost: ReducedCost, V: ca.MX, f_rest: ca.MX, scale: float) -> tuple[dict, dict]:
    """The NLP and the ``nlpsol`` options of a problem whose cost is ``f_rest + scale · Σ_k ρ̂_k``.

    The rest of the problem is expanded to SX and differentiated by CasADi, as for any
    objective; the learned part comes with its own gradient and Hessian.
    """
    x, nx, ng = problem.x, problem.x.shape[0], problem.g.shape[0]
    select = ca.Function("select", [x], [ca.jacobian(V, x)])(np.zeros(nx))  # V = select · x (constant)
    G = ca.Function("g", [x], [problem.g]).expand()
    F = ca.Function("f_rest", [x], [f_rest]).expand()
    xs, lf, lg = ca.SX.sym("x", nx), ca.SX.sym("lam_f"), ca.SX.sym("lam_g", ng)
    gs = G(xs)
    hess_rest = ca.Function("hess_rest", [xs, lf, lg], [ca.hessian(lf * F(xs) + ca.dot(lg, gs), xs)[0]])
    jac_g = ca.Function(
        "jac_g", [xs, ca.SX.sym("p", 0)], [gs, ca.jacobian(gs, xs)], ["x", "p"], ["g", "jac_g_x"]
    )
    grad_rest = ca.Function("grad_rest", [xs], [ca.gradient(F(xs), xs)])
    xm, pm, lfm, lgm = ca.MX.sym("x", nx), ca.MX.sym("p", 0), ca.MX.sym("lam_f"), ca.MX.sym("lam_g", ng)
    Vm = ca.mtimes(select, xm)
    cb = cost.callbacks
    fm = F(xm) + scale * cb["sum"](Vm)
    grad = grad_rest(xm) + scale * ca.mtimes(select.T, cb["gradient"](Vm))
    H = hess_rest(xm, lfm, lgm) + lfm * scale * ca.mtimes(ca.mtimes(select.T, cb["hessian"](Vm)), select)
    grad_f = ca.Function("grad_f", [xm, pm], [fm, grad], ["x", "p"], ["f", "grad"])
    names = ["x", "p", "lam_f", "lam_g"]
    hess_lag = ca.Function("hess_lag", [xm, pm, lfm, lgm], [ca.triu(H)], names, ["hess"])
    opts = {"grad_f": grad_f, "jac_g": jac_g, "hess_lag": hess_lag, "expand": False, "calc_lam_p": False}
    return {"x": xm, "f": fm, "g": G(xm)}, opts


def reduced_term(problem, cost: ReducedCost, V: ca.MX, scale: float):
    """``scale · Σ_k ρ̂_k`` as a :class:`~trajopt.transcription.knots.assembly.CostTerm` maker.

    For the NLP assembled from knot functions: value, gradient and the upper triangle of
    the Hessian come from the callbacks, placed at the entries of ``x`` that ``V`` selects.
    """
    from trajopt.transcription.knots.assembly import CostTerm, selection_index

    at = selection_index(problem.x, [V]).ravel()
    nx = problem.x.shape[0]
    rows, cols = (np.asarray(i, dtype=np.int64) for i in cost.hessian_sparsity.get_triplet())
    upper = np.flatnonzero(at[rows] <= at[cols])
    spread = ca.DM(ca.Sparsity.triplet(nx, at.size, at.tolist(), list(range(at.size))), 1.0)
    cb = cost.callbacks

    def term(x: ca.MX) -> CostTerm:
        Vx = x[at.tolist()]
        hessian = scale * ca.vec(cb["hessian"](Vx).nz[upper.tolist()])
        return CostTerm(scale * cb["sum"](Vx), scale * ca.mtimes(spread, cb["gradient"](Vx)), hessian,
                        at[rows[upper]], at[cols[upper]])  # fmt: skip

    return term
