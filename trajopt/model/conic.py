"""Thin wrapper of the Clarabel conic solver: settings, a solution dataclass, pattern reuse."""

from __future__ import annotations

import time
from dataclasses import dataclass

import clarabel
import numpy as np
import scipy.sparse as sp

_STATUS = {
    "Solved": "solved",
    "AlmostSolved": "almost_solved",
    "PrimalInfeasible": "infeasible",
    "AlmostPrimalInfeasible": "infeasible",
    "DualInfeasible": "unbounded",
    "AlmostDualInfeasible": "unbounded",
    "MaxIterations": "max_iterations",
    "MaxTime": "max_time",
    "NumericalError": "numerical_error",
    "InsufficientProgress": "insufficient_progress",
}
CONVERGED = ("solved", "almost_solved")


@dataclass(frozen=True)
class ConicSolution:
    """Primal ``x``, slacks ``s`` and duals ``z`` of ``min ½xᵀPx + qᵀx, Ax + s = b, s ∈ K``."""

    x: np.ndarray
    s: np.ndarray
    z: np.ndarray
    status: str
    iterations: int
    primal_residual: float
    dual_residual: float
    solve_time: float
    """Seconds spent in Clarabel's ``solve()`` (set-up excluded)."""
    objective: float = float("nan")
    """Primal objective at ``x``."""
    dual_objective: float = float("nan")
    """Dual objective at ``z``; ``objective − dual_objective`` is the duality gap."""

    @property
    def converged(self) -> bool:
        """True when Clarabel reports ``Solved`` or ``AlmostSolved``."""
        return self.status in CONVERGED


def default_settings(max_iter: int = 100) -> clarabel.DefaultSettings:
    """Quiet, single-threaded settings that allow in-place data updates."""
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    settings.presolve_enable = False
    settings.input_sparse_dropzeros = False
    settings.max_threads = 1
    settings.max_iter = max_iter
    return settings


def _solution(solver: clarabel.DefaultSolver) -> ConicSolution:
    start = time.perf_counter()
    sol = solver.solve()
    elapsed = time.perf_counter() - start
    status = str(sol.status).split(".")[-1]
    return ConicSolution(
        x=np.array(sol.x),
        s=np.array(sol.s),
        z=np.array(sol.z),
        status=_STATUS.get(status, status.lower()),
        iterations=int(sol.iterations),
        primal_residual=float(sol.r_prim),
        dual_residual=float(sol.r_dual),
        solve_time=elapsed,
        objective=float(sol.obj_val),
        dual_objective=float(sol.obj_val_dual),
    )


def solve_conic(P, q, A, b, cones, settings=None) -> ConicSolution:
    """Solve one conic program with Clarabel."""
    solver = clarabel.DefaultSolver(
        sp.csc_matrix(P),
        np.asarray(q, float),
        sp.csc_matrix(A),
        np.asarray(b, float),
        cones,
        settings or default_settings(),
    )
    return _solution(solver)


class PatternSolver:
    """A Clarabel solver kept alive for many programs with one sparsity pattern of ``A``.

    The first :meth:`solve` builds the solver; later ones copy the new values of ``A`` and
    ``b`` in, skipping allocation and symbolic set-up (Clarabel's data updating).
    """

    def __init__(self, shape, rows, indptr, q, cones, settings=None):
        self._shape = tuple(shape)
        self._rows, self._indptr = np.asarray(rows), np.asarray(indptr)
        self._q = np.asarray(q, float)
        self._cones = cones
        self._settings = settings or default_settings()
        self._solver: clarabel.DefaultSolver | None = None

    def reset(self) -> None:
        """Forget the kept solver: the next :meth:`solve` builds a fresh one.

        An updated Clarabel solver's result can differ in the last digits (1e-11 relative)
        with what it solved before; a caller that needs bit-equal repeats resets first.
        """
        self._solver = None

    def solve(self, A_data: np.ndarray, b: np.ndarray) -> ConicSolution:
        """Solve with the CSC values ``A_data`` (in the pattern's order) and ``b``."""
        b = np.asarray(b, float)
        if self._solver is None:
            n = self._shape[1]
            A = sp.csc_matrix((A_data, self._rows, self._indptr), shape=self._shape)
            P = sp.csc_matrix((n, n))
            self._solver = clarabel.DefaultSolver(P, self._q, A, b, self._cones, self._settings)
        else:
            self._solver.update(A=A_data, b=b)
        return _solution(self._solver)
