"""Whether a state has a SUF at all: its limits and pyramids (``docs/DESIGN.md`` §2–3.1).

A state that violates a torque limit or a pyramid by more than the solvers' feasibility
tolerance has no SUF; the solvers report it as ``invalid_state`` with the violations this
module lists. A state within the tolerance is treated as on the boundary: its negative
margins and slacks are clipped to 0 (:func:`clipped_margins`, :func:`torque_slack`,
:func:`torque_room`) before any SUF program is built, so the affine SUF, ρ* and the vertex
bound are those of the nearest state on the boundary (DESIGN §3.1).
"""

from __future__ import annotations

import numpy as np

from trajopt.model.friction import FACE_NAMES, contact_pyramids
from trajopt.model.robots import Robot
from trajopt.model.state import StanceState
from trajopt.suf.program import face_margins

IPOPT_FEASIBILITY = 1e-8
"""[N, N·m] IPOPT's ``constr_viol_tol`` of ``trajopt.transcription.solve.SolveOptions`` (a test keeps
them equal). IPOPT also relaxes every bound by ``min(constr_viol_tol, bound_relax_factor·max(1, |bound|))``
(``bound_relax_factor`` 1e-8 by default) and measures the violation against the relaxed bound, so a
``Solve_Succeeded`` plan can be outside a pyramid row or a torque bound by up to twice this."""
VIOLATION_TOL = 2 * IPOPT_FEASIBILITY
"""[N, N·m] Absolute floor of the tolerance: a solved plan's rows are within this of their bounds."""
VIOLATION_RTOL = 1e-8
"""Tolerance relative to the row's scale (``‖λ_c‖`` for a pyramid row, ``τ_max,i`` for a torque): Clarabel's
``tol_feas`` (the forces of :mod:`trajopt.suf.best_forces` and :mod:`trajopt.model.equilibrium`) and
IPOPT's ``bound_relax_factor`` are relative 1e-8, and round-off grows with the magnitude."""


def violation_tol(scale) -> np.ndarray:
    """``max(VIOLATION_TOL, VIOLATION_RTOL · |scale|)`` elementwise: how far outside a row may still be."""
    return np.maximum(VIOLATION_TOL, VIOLATION_RTOL * np.abs(np.asarray(scale, float)))


def pyramid_tol(state: StanceState) -> np.ndarray:
    """(n_c, 1) tolerance of each contact's pyramid rows [N], scaled by the contact force ``‖λ_c‖``."""
    return violation_tol(np.linalg.norm(state.lam.reshape(-1, 3), axis=1))[:, None]


def torque_tol(robot: Robot) -> np.ndarray:
    """(n_j,) tolerance of each torque limit [N·m], scaled by the limit ``τ_max,i``."""
    return violation_tol(robot.tau_max)


def state_pyramids(robot: Robot, state: StanceState) -> np.ndarray:
    """(n_c, 5, 3) pyramid rows of every contact of the state (DESIGN §2)."""
    return contact_pyramids(state.q, robot.spec.floating_base, state.normals, state.mu)


def state_violations(robot: Robot, state: StanceState, margins=None) -> tuple[str, ...]:
    """Limits and pyramids the state violates beyond the tolerance (empty for a valid state)."""
    if margins is None:
        margins = face_margins(state_pyramids(robot, state), state.lam)
    out = []
    for i in np.flatnonzero(np.abs(state.tau) > robot.tau_max + torque_tol(robot)):
        name, tau = robot.actuated_joint_names[i], abs(state.tau[i])
        out.append(f"torque {name}: |tau| = {tau:.6g} > limit {robot.tau_max[i]:.6g}")
    for c, k in zip(*np.nonzero(margins < -pyramid_tol(state))):
        name, face = state.contacts[c], FACE_NAMES[k]
        out.append(f"friction {name} {face}: outside the pyramid by {-margins[c, k]:.6g} N")
    return tuple(out)


def _clip(values: np.ndarray, tol: np.ndarray) -> np.ndarray:
    """``values`` with the entries in ``[−tol, 0)`` set to 0 (farther ones are left: the state is invalid)."""
    return np.where((values < 0) & (values >= -tol), 0.0, values)


def clipped_margins(state: StanceState, margins: np.ndarray) -> np.ndarray:
    """(n_c, 5) face margins ``−a·λ_c``, clipped at 0 within :func:`pyramid_tol`."""
    return _clip(margins, pyramid_tol(state))


def torque_slack(robot: Robot, tau: np.ndarray) -> np.ndarray:
    """``min(τ_U − τ, τ − τ_L)`` per joint, clipped at 0 within :func:`torque_tol`."""
    return _clip(robot.tau_max - np.abs(tau), torque_tol(robot))


def torque_room(robot: Robot, tau: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(τ_U − τ, τ − τ_L)`` per joint, each clipped at 0 within :func:`torque_tol`."""
    tol = torque_tol(robot)
    return _clip(robot.tau_max - tau, tol), _clip(robot.tau_max + tau, tol)
