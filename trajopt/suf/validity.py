"""Whether a state has a SUF at all: its limits and pyramids (``docs/DESIGN.md`` §2–3.1).

A state that violates a torque limit or a pyramid has no SUF; the solvers report it as
``invalid_state`` with the violations this module lists.
"""

from __future__ import annotations

import numpy as np

from trajopt.model.friction import FACE_NAMES, contact_pyramids
from trajopt.model.robots import Robot
from trajopt.model.state import StanceState
from trajopt.suf.program import face_margins

VIOLATION_TOL = 1e-8
"""A torque slack or pyramid margin below ``-VIOLATION_TOL`` makes a state invalid."""


def state_pyramids(robot: Robot, state: StanceState) -> np.ndarray:
    """(n_c, 5, 3) pyramid rows of every contact of the state (DESIGN §2)."""
    return contact_pyramids(state.q, robot.spec.floating_base, state.normals, state.mu)


def state_violations(robot: Robot, state: StanceState, margins=None) -> tuple[str, ...]:
    """Limits and pyramids the state itself violates (empty for a valid state)."""
    if margins is None:
        margins = face_margins(state_pyramids(robot, state), state.lam)
    out = []
    for i in np.flatnonzero(np.abs(state.tau) > robot.tau_max + VIOLATION_TOL):
        name, tau = robot.actuated_joint_names[i], abs(state.tau[i])
        out.append(f"torque {name}: |tau| = {tau:.6g} > limit {robot.tau_max[i]:.6g}")
    for c, k in zip(*np.nonzero(margins < -VIOLATION_TOL)):
        name, face = state.contacts[c], FACE_NAMES[k]
        out.append(f"friction {name} {face}: outside the pyramid by {-margins[c, k]:.6g} N")
    return tuple(out)


def torque_slack(robot: Robot, tau: np.ndarray) -> np.ndarray:
    """``min(τ_U − τ, τ − τ_L)`` per joint, clipped at 0 within ``VIOLATION_TOL``."""
    slack = robot.tau_max - np.abs(tau)
    return np.where((slack < 0) & (slack >= -VIOLATION_TOL), 0.0, slack)
