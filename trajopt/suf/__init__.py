"""The SUF of one state (``docs/DESIGN.md`` §3): the affine SUF and certified bounds of the true SUF ρ*.

The Clarabel wrapper the programs share is :mod:`trajopt.model.conic` (the equilibrium uses it too).

- :mod:`~trajopt.suf.program`: the affine-SUF cone program, built (not solved);
- :mod:`~trajopt.suf.validity`: whether a state has a SUF at all (limits, pyramids);
- :mod:`~trajopt.suf.affine`: solving it for one or many states, and the fixed-base closed form;
- :mod:`~trajopt.suf.certify`: the solver settings and the independent check of a converged answer;
- :mod:`~trajopt.suf.limb_lock`: the SUF with one contact limb locked;
- :mod:`~trajopt.suf.rho_star`: ρ* by radial LPs and inner-hull refinement;
- :mod:`~trajopt.suf.vertex`: the vertex rule, a second certified lower bound of ρ* (one LP);
- :mod:`~trajopt.suf.sensitivity`: dρ/du of the affine SUF from its duals.
"""

from trajopt.suf.affine import (
    AffineSufResult,
    Binding,
    SufBatchSolver,
    affine_suf,
    fixed_base_closed_form,
)
from trajopt.suf.limb_lock import LimbLock, limb_lock_analysis
from trajopt.suf.rho_star import TrueSufResult, true_suf, true_suf_bounds, true_suf_many, true_suf_of_state

__all__ = [
    "AffineSufResult",
    "Binding",
    "LimbLock",
    "SufBatchSolver",
    "TrueSufResult",
    "affine_suf",
    "fixed_base_closed_form",
    "limb_lock_analysis",
    "true_suf",
    "true_suf_bounds",
    "true_suf_many",
    "true_suf_of_state",
]
