"""The NLP handed to IPOPT from per-knot functions (``docs/DESIGN.md`` §4.3).

The constraint rows are the mapped blocks (a :class:`MappedRows` each: one knot function at
every column of an index matrix into ``x``) and the remainder (the few rows written as
plain expressions: single-knot targets, free footholds, lifted layers), expanded to SX as
before. The constraint Jacobian and the Hessian of the Lagrangian are index gathers of
the mapped functions' own derivatives, one column per knot, plus the remainder's, so no
symbolic work grows with the knots: ``nlpsol`` receives ``jac_g``, ``hess_lag`` and
``grad_f`` and differentiates nothing.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from trajopt.transcription.knots.function import KnotFunction, Pattern


@dataclass(frozen=True)
class MappedRows:
    """Rows ``[start, start + n_out · knots)`` of ``g``: ``function`` at each column of ``index``."""

    name: str
    start: int
    function: KnotFunction
    index: np.ndarray
    """(n_in, knots) entries of ``x`` that make each knot's input ``z``."""
    constants: np.ndarray
    """(n_constants, knots) each knot's constants ``c``."""

    @property
    def stop(self) -> int:
        """One past the last row."""
        return self.start + self.function.n_out * self.index.shape[1]


@dataclass(frozen=True)
class CostTerm:
    """A cost term with its own derivatives, as MX of ``x``: value, gradient, Hessian nonzeros."""

    value: ca.MX
    gradient: ca.MX
    hessian: ca.MX
    """Nonzeros of the upper triangle, at :attr:`hessian_rows`, :attr:`hessian_cols` of ``x``."""
    hessian_rows: np.ndarray
    hessian_cols: np.ndarray


def selection_index(x: ca.MX, args: Sequence[ca.MX]) -> np.ndarray:
    """``index`` with ``vertcat(args) = x[index]``; ValueError unless the arguments are entries of ``x``."""
    stacked = ca.vertcat(*args)
    select = ca.Function("select", [x], [stacked])
    n = x.shape[0]
    at = np.array(select(np.arange(n, dtype=float)))
    shifted = np.array(select(2.0 * np.arange(n, dtype=float) + 1.0))
    index = np.rint(at).astype(np.int64)
    if not (
        np.array_equal(at, index) and np.array_equal(shifted, 2.0 * at + 1.0) and index.min(initial=0) >= 0
    ):
        raise ValueError("a mapped block's arguments must be entries of the variables, not expressions")
    return index


def _sparse(shape: tuple[int, int], rows: np.ndarray, cols: np.ndarray, weights: np.ndarray,
            values: ca.MX) -> ca.MX:  # fmt: skip
    """The sparse matrix with ``values[e] · weights[e]`` added at ``(rows[e], cols[e])``."""
    key = cols.astype(np.int64) * shape[0] + rows
    unique, inverse = np.unique(key, return_inverse=True)
    sp = ca.Sparsity.triplet(shape[0], shape[1], (unique % shape[0]).tolist(), (unique // shape[0]).tolist())
    if unique.size == key.size and np.all(weights == 1.0):
        nz = values[np.argsort(inverse).tolist()] if key.size else ca.MX(0, 1)
    else:
        gather = ca.Sparsity.triplet(unique.size, key.size, inverse.tolist(), list(range(key.size)))
        nz = ca.mtimes(ca.DM(gather, weights), values)
    return ca.MX(sp, nz)


def _knot_inputs(x: ca.MX, block: MappedRows) -> ca.MX:
    n_in, knots = block.index.shape
    return ca.reshape(x[block.index.ravel(order="F").tolist()], n_in, knots)


def _jacobian_triplets(block: MappedRows) -> tuple[np.ndarray, np.ndarray]:
    p, knots, m = block.function.jacobian_pattern, block.index.shape[1], block.function.n_out
    c = np.repeat(np.arange(knots), p.nnz)
    rows = block.start + c * m + np.tile(p.rows, knots)
    cols = block.index[np.tile(p.cols, knots), c]
    return rows, cols


def _hessian_triplets(index: np.ndarray, rows: np.ndarray, cols: np.ndarray):
    """Global upper-triangle positions and weights of local upper-triangle entries at every column."""
    knots = index.shape[1]
    c = np.repeat(np.arange(knots), rows.size)
    a, b = index[np.tile(rows, knots), c], index[np.tile(cols, knots), c]
    weights = np.where((a == b) & (np.tile(rows, knots) != np.tile(cols, knots)), 2.0, 1.0)
    return np.minimum(a, b), np.maximum(a, b), weights


@dataclass
class _Pieces:
    """What the NLP's functions are assembled from: values with their rows, triplets of the derivatives."""

    g: list = field(default_factory=list)
    """(rows of ``g``, values for ``jac_g``, values for the NLP's ``g``)."""
    jac: list = field(default_factory=list)
    """(rows, columns, weights, nonzeros)."""
    hess: list = field(default_factory=list)

    def add_block(self, block: MappedRows, fun: KnotFunction, x: ca.MX, lam_g: ca.MX) -> None:
        knots = block.index.shape[1]
        Z, C = _knot_inputs(x, block), ca.DM(block.constants)
        value, jac = fun.jacobian.map(knots)(Z, C)
        self.g.append((np.arange(block.start, block.stop), ca.vec(value), ca.vec(fun.value.map(knots)(Z, C))))
        rows, cols = _jacobian_triplets(block)
        self.jac.append((rows, cols, np.ones(rows.size), ca.vec(jac)))
        W = ca.reshape(lam_g[block.start : block.stop], fun.n_out, knots)
        a, b, w = _hessian_triplets(block.index, fun.hessian_pattern.rows, fun.hessian_pattern.cols)
        self.hess.append((a, b, w, ca.vec(fun.hessian.map(knots)(Z, C, W))))

    def g_of(self, which: int) -> ca.MX:
        order = np.argsort(np.concatenate([p[0] for p in self.g]))
        return ca.vertcat(*[p[which] for p in self.g])[order.tolist()]

    @staticmethod
    def matrix(shape: tuple[int, int], pieces: list) -> ca.MX:
        rows, cols, weights = (np.concatenate([p[i] for p in pieces]) for i in range(3))
        return _sparse(shape, rows, cols, weights, ca.vertcat(*[p[3] for p in pieces]))


def _rest(x: ca.MX, f_rest: ca.MX, remainder_rows: np.ndarray, remainder: ca.MX):
    """The remainder rows and ``f_rest`` expanded to SX: value function, Hessian function, patterns."""
    xs, lf, lr = ca.SX.sym("x", x.shape[0]), ca.SX.sym("lam_f"), ca.SX.sym("lam_g", remainder_rows.size)
    g_r, f_r = ca.Function("rest", [x], [remainder, f_rest]).expand()(xs)
    jac_r, hess_r = ca.jacobian(g_r, xs), ca.triu(ca.hessian(lf * f_r + ca.dot(lr, g_r), xs)[0])
    rest = ca.Function("rest", [xs], [g_r, f_r, ca.gradient(f_r, xs), ca.vec(jac_r.nz[:])])
    rest_hess = ca.Function("rest_hess", [xs, lf, lr], [ca.vec(hess_r.nz[:])])
    return rest, rest_hess, Pattern.of(jac_r.sparsity()), Pattern.of(hess_r.sparsity())


def knot_nlp(x: ca.MX, f_rest: ca.MX, remainder_rows: np.ndarray, remainder: ca.MX,
             mapped: Sequence[MappedRows], n_rows: int, cost: Callable[[ca.MX], CostTerm] | None = None,
             current=lambda f: f) -> tuple[dict, dict]:  # fmt: skip
    """The NLP dict and ``nlpsol`` options (see the module docstring).

    ``f_rest`` and ``remainder`` (the rows ``remainder_rows`` of ``g``) are expressions in
    ``x`` that expand to SX; ``cost`` makes a term with its own derivatives of the NLP's ``x``;
    ``current`` maps each knot function to the version to evaluate (its compiled one).
    """
    nx = x.shape[0]
    rest, rest_hess, jp, hp = _rest(x, f_rest, remainder_rows, remainder)
    xm, pm, lfm = ca.MX.sym("x", nx), ca.MX.sym("p", 0), ca.MX.sym("lam_f")
    lgm = ca.MX.sym("lam_g", n_rows)
    g_r, f_m, grad_m, jac_r = rest(xm)
    h_r = rest_hess(xm, lfm, lgm[remainder_rows.tolist()])
    jac = (remainder_rows[jp.rows], jp.cols, np.ones(jp.nnz), jac_r)
    pieces = _Pieces([(remainder_rows, g_r, g_r)], [jac], [(hp.rows, hp.cols, np.ones(hp.nnz), h_r)])
    for block in mapped:
        pieces.add_block(block, current(block.function), xm, lgm)
    if cost is not None:
        term = cost(xm)
        f_m, grad_m = f_m + term.value, grad_m + term.gradient
        pieces.hess.append(
            (term.hessian_rows, term.hessian_cols, np.ones(term.hessian_rows.size), lfm * term.hessian)
        )
    J, H = _Pieces.matrix((n_rows, nx), pieces.jac), _Pieces.matrix((nx, nx), pieces.hess)
    opts = {
        "grad_f": ca.Function("grad_f", [xm, pm], [f_m, grad_m], ["x", "p"], ["f", "grad"]),
        "jac_g": ca.Function("jac_g", [xm, pm], [pieces.g_of(1), J], ["x", "p"], ["g", "jac_g_x"]),
        "hess_lag": ca.Function("hess_lag", [xm, pm, lfm, lgm], [H], ["x", "p", "lam_f", "lam_g"], ["hess"]),
        "expand": False,
        "calc_lam_p": False,
        "no_nlp_grad": True,
    }
    return {"x": xm, "f": f_m, "g": pieces.g_of(2)}, opts
