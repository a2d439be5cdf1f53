"""Limb lock (thesis 5.4.4, ``docs/DESIGN.md`` §3.1): the SUF when one contact limb cannot react."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from trajopt.model.state import StanceState
from trajopt.suf.affine import SufBatchSolver


@dataclass(frozen=True)
class LimbLock:
    """SUF with one contact limb locked (thesis 5.4.4, DESIGN §3.1)."""

    contact: str
    rho: float
    status: str

    def drop(self, rho_full: float) -> float:
        """Relative loss of SUF when this limb cannot react."""
        return 1.0 - self.rho / rho_full if rho_full > 0 else np.nan


def limb_lock_analysis(solver: SufBatchSolver, state: StanceState) -> list[LimbLock]:
    """Re-solve with each contact's ``K̄_λ`` rows and its leg's ``K̄_τ`` rows fixed to zero."""
    out = []
    for name in state.contacts:
        res = solver.solve(state, locked=(name,))
        out.append(LimbLock(name, res.rho, res.status))
    return out
