"""Solver settings of the SUF programs and the independent certification of a converged answer.

:func:`classify` reports a solve as ``solved`` only when the answer satisfies the constraints
recomputed from the state's data (:func:`constraint_violation`) and its duality gap is small;
the affine SUF (:mod:`trajopt.suf.affine`) and ρ_best (:mod:`trajopt.suf.best_forces`) share them.
"""

from __future__ import annotations

import numpy as np

from trajopt.model.conic import CONVERGED, default_settings


def suf_settings():
    """Clarabel settings for the SUF program: defaults without iterative refinement.

    Why refinement is off: DESIGN §6 (its measurement: ``bench/NOTES.md`` §suf); the tests
    compare every solve with independent references.
    """
    settings = default_settings()
    settings.iterative_refinement_enable = False
    return settings


RETRY_STATUSES = ("numerical_error", "insufficient_progress")
"""Solver failures that :meth:`~trajopt.suf.affine.SufBatchSolver.solve` retries once, carefully."""


def careful_suf_settings():
    """Settings of the retry: iterative refinement and presolve on, more static regularisation.

    On 40,000 sampled stances (seed 1, a quarter with a lifted foot) 81 solves stopped with
    ``numerical_error`` or ``insufficient_progress`` under :func:`suf_settings`, mostly on
    three-contact stances; these settings solved every one of the ten examined.
    """
    settings = default_settings()
    settings.presolve_enable = True
    settings.static_regularization_constant = 1e-7
    return settings


CERTIFY_TOL = {"solved": 1e-6, "almost_solved": 1e-4}
"""Relative violation of DESIGN §3.1's constraints above which a converged solve is not reported as such."""
GAP_TOL = 1e-4
"""Relative duality gap of a ``solved`` answer: ρ is then within 0.01 % of the optimum (DESIGN §6).

Clarabel's own test (relative gap 1e-8) sits below the interior-point floor of some robots:
on example-robot-data's B1 + Z1, 181 of 400 random stances stopped ``AlmostSolved`` with
gaps of 1e-6 to 1e-5 of ρ, while ρ agreed with SCS to 1e-6 relative and the gains were
feasible to 1e-13. ``solved`` here means what it says on any robot: the gains satisfy the
recomputed constraints to 1e-6 (so ρ is a certified lower bound) and the gap is at most
1e-4 of ρ, both checked by :func:`classify`; Clarabel's own status is kept in ``solver_status``."""


def classify(solver_status: str, violation: float, gap: float, objective: float) -> str:
    """The reported status of a solve from Clarabel's status and the independent checks."""
    if solver_status not in CONVERGED:
        return solver_status
    if violation <= CERTIFY_TOL["solved"] and gap <= GAP_TOL * max(1.0, abs(objective)):
        return "solved"
    return solver_status if violation <= CERTIFY_TOL[solver_status] else "uncertified"


def constraint_violation(J_s, J_e, pyramids, slack, lam, rho, K_bar, n_base: int) -> float:
    """Largest violation of the §3.1 constraints by ``(ρ, K̄_λ)``, relative to the data's magnitude.

    Recomputed from the state's data, independently of the solver's own residuals: base
    balance, torque cones and friction cones.
    """
    K_tau = -(J_s[:, n_base:].T @ K_bar + rho * J_e[:, n_base:].T)
    scale = 1.0 + rho * np.abs(J_e).max() + np.abs(slack).max(initial=0.0) + np.abs(lam).max(initial=0.0)
    worst = [np.linalg.norm(K_tau, axis=1) - slack]
    if n_base:
        worst.append(np.abs(J_s[:, :n_base].T @ K_bar + rho * J_e[:, :n_base].T).ravel())
    for c, P in enumerate(pyramids):
        Kc = K_bar[3 * c : 3 * c + 3]
        worst.append(P @ lam[3 * c : 3 * c + 3] + np.linalg.norm(P @ Kc, axis=1))
    return float(max(w.max(initial=-np.inf) for w in worst)) / scale
