"""End-effector task constraints: positions, a plane, orientation holds (``docs/DESIGN.md`` §4–5)."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pinocchio as pin

from trajopt.model.kinematics import frame_positions
from trajopt.model.robots import Robot
from trajopt.model.symbolic import SymbolicRobot
from trajopt.transcription.builder import Context


def ee_pose_error(sym: SymbolicRobot, frame: str, R_target: np.ndarray | None = None) -> ca.Function:
    """EE position and orientation error ``vee(R_tᵀR − RᵀR_t)/2`` (zero at ``R = R_t``).

    ``R_target`` None: the rotation is the function's second input (its 9 entries, column-major).
    """
    q = ca.SX.sym("q", sym.nq)
    target = ca.SX.sym("R_target", 9) if R_target is None else None
    R_t = ca.reshape(target, 3, 3) if R_target is None else ca.DM(R_target)
    R, p = sym.frame_placement(q, frame)
    E = R_t.T @ R
    err = 0.5 * ca.vertcat(E[2, 1] - E[1, 2], E[0, 2] - E[2, 0], E[1, 0] - E[0, 1])
    return ca.Function("ee_pose", [q] + ([target] if target is not None else []), [p, err])


EE_ROWS = ("ee_position", "ee_height", "ee_orientation")


def _ee_rows(sym: SymbolicRobot, frame: str, name: str) -> ca.Function:
    """One of :data:`EE_ROWS` as a function of ``q`` and its constant (target, height or rotation)."""
    q, R_t = ca.SX.sym("q", sym.nq), ca.SX.sym("R_target", 9)
    target = ca.SX.sym("target", 3 if name == "ee_position" else 1)
    p, err = ee_pose_error(sym, frame)(q, R_t)
    if name == "ee_orientation":
        return ca.Function(name, [q, R_t], [err])
    return ca.Function(name, [q, target], [p - target if name == "ee_position" else p[2] - target])


def _ee_function(c: Context, name: str):
    frame = c.robot.spec.ee_frame
    return c.functions.get(name, {"frame": frame}, lambda: _ee_rows(c.sym, frame, name), constants=1)


def ee_rotation(robot: Robot, data, q: np.ndarray) -> np.ndarray:
    """World rotation of the EE frame at ``q`` (numeric)."""
    pin.framesForwardKinematics(robot.model, data, q)
    return np.array(data.oMf[robot.frame_id(robot.spec.ee_frame)].rotation)


def constrain_end_effector(c: Context, data, q_init: np.ndarray) -> dict[int, np.ndarray]:
    """EE positions, plane and orientation holds; returns the required positions by knot."""
    robot, task, M = c.robot, c.task, c.task.knots
    R0 = ee_rotation(robot, data, q_init).ravel(order="F")
    p0 = frame_positions(robot, data, q_init, (robot.spec.ee_frame,))[0]
    targets = {min(k, M - 2): p for k, p in task.ee_positions(p0).items()}
    orient = sorted({min(task.knot(t.at), M - 2) for t in task.targets if t.hold_orientation})
    path = task.hold_ee or task.circle_radius > 0  # a position at every knot, not a target at an instant
    at = sorted(k for k in targets if 1 <= k < M - 1)
    plane = [k for k in range(1, M - 1) if k not in targets] if task.plane else []
    orient = [k for k in orient if 1 <= k < M - 1]
    if at:
        position = _ee_function(c, "ee_position")
        c.b.constrain_mapped("EE position", position, (c.Q[:, at],), 0.0, 0.0, knots=at, point=not path,
                             constants=np.array([targets[k] for k in at]).T)  # fmt: skip
    if plane:
        height = _ee_function(c, "ee_height")
        c.b.constrain_mapped("EE plane", height, (c.Q[:, plane],), 0.0, 0.0, knots=plane, constants=[p0[2]])
    if orient:
        rotation = _ee_function(c, "ee_orientation")
        c.b.constrain_mapped("EE orientation", rotation, (c.Q[:, orient],), 0.0, 0.0, knots=orient,
                             point=True, constants=R0)  # fmt: skip
    return targets
