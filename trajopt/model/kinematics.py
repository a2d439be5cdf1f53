"""Numeric kinematics and dynamics quantities from Pinocchio (DESIGN §1).

Pure functions of ``(robot, data, q, ...)``: the caller owns the Pinocchio ``Data``.
Jacobians are the 3 linear rows in ``LOCAL_WORLD_ALIGNED``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from trajopt.model.robots import Robot

GRAVITY = np.array([0.0, 0.0, -9.81])
"""DESIGN §1: the reference gravity; Pinocchio's default model gravity."""


@dataclass(frozen=True)
class StanceJacobians:
    """Jacobians of one configuration: ``J_s`` stacks the contacts, ``J_e`` is the force frame."""

    J_s: np.ndarray
    """(3 n_c, n_v) contact Jacobians, linear rows, world-aligned."""
    J_e: np.ndarray
    """(3, n_v) Jacobian of the frame where the disturbance acts."""


def frame_positions(robot: Robot, data: pin.Data, q: np.ndarray, frames: tuple[str, ...]) -> np.ndarray:
    """World positions (n, 3) of the named frames."""
    pin.framesForwardKinematics(robot.model, data, q)
    return np.array([data.oMf[robot.frame_id(f)].translation for f in frames]).reshape(-1, 3)


def at_origin(robot: Robot, q: np.ndarray) -> np.ndarray:
    """``q`` with a floating base moved to the world origin (orientation and joints kept).

    World-aligned linear Jacobians, gravity torques and pyramids do not depend on where the
    robot stands, so every SUF quantity is computed here: a base at 1e30 m gives the same
    numbers as one at 0 instead of losing every digit to round-off (``docs/DESIGN.md`` §1).
    """
    if not robot.spec.floating_base:
        return q
    q = np.array(q, dtype=float)
    q[:3] = 0.0
    return q


def stance_jacobians(
    robot: Robot, data: pin.Data, q: np.ndarray, contacts: tuple[str, ...], frame: str
) -> StanceJacobians:
    """Linear world-aligned Jacobians of the contact frames and of ``frame`` at ``q`` (translation-free)."""
    model = robot.model
    q = at_origin(robot, q)
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    ref = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED

    def linear(name: str, role: str) -> np.ndarray:
        return pin.getFrameJacobian(model, data, robot.frame_id(name, role), ref)[:3]

    rows = [linear(c, "contact frame") for c in contacts]
    J_s = np.vstack(rows) if rows else np.zeros((0, model.nv))
    return StanceJacobians(J_s=J_s, J_e=linear(frame, "frame"))


def inverse_dynamics(
    robot: Robot,
    data: pin.Data,
    q: np.ndarray,
    v: np.ndarray,
    a: np.ndarray,
    J_s: np.ndarray,
    lam: np.ndarray,
) -> np.ndarray:
    """Generalised forces ``M a + h - J_sᵀ λ`` (n_v); DESIGN §1 with ``f = 0``.

    For a consistent state the base rows are zero and the joint rows are ``τ``.
    """
    return pin.rnea(robot.model, data, at_origin(robot, q), v, a) - J_s.T @ lam
