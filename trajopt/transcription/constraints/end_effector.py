"""End-effector task constraints: positions, a plane, orientation holds (``docs/DESIGN.md`` §4–5)."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pinocchio as pin

from trajopt.model.kinematics import frame_positions
from trajopt.model.robots import Robot
from trajopt.model.symbolic import SymbolicRobot
from trajopt.transcription.builder import Context


def ee_pose_error(sym: SymbolicRobot, frame: str, R_target: np.ndarray) -> ca.Function:
    """EE position and orientation error ``vee(R_tᵀR − RᵀR_t)/2`` (zero at ``R = R_t``)."""
    q = ca.SX.sym("q", sym.nq)
    R, p = sym.frame_placement(q, frame)
    E = ca.DM(R_target).T @ R
    err = 0.5 * ca.vertcat(E[2, 1] - E[1, 2], E[0, 2] - E[2, 0], E[1, 0] - E[0, 1])
    return ca.Function("ee_pose", [q], [p, err])


def ee_rotation(robot: Robot, data, q: np.ndarray) -> np.ndarray:
    """World rotation of the EE frame at ``q`` (numeric)."""
    pin.framesForwardKinematics(robot.model, data, q)
    return np.array(data.oMf[robot.frame_id(robot.spec.ee_frame)].rotation)


def constrain_end_effector(c: Context, data, q_init: np.ndarray) -> dict[int, np.ndarray]:
    """EE positions, plane and orientation holds; returns the required positions by knot."""
    robot, task, M = c.robot, c.task, c.task.knots
    pose = ee_pose_error(c.sym, robot.spec.ee_frame, ee_rotation(robot, data, q_init))
    p0 = frame_positions(robot, data, q_init, (robot.spec.ee_frame,))[0]
    targets = {min(k, M - 2): p for k, p in task.ee_positions(p0).items()}
    orient = {min(task.knot(t.at), M - 2) for t in task.targets if t.hold_orientation}
    path = task.hold_ee or task.circle_radius > 0  # a position at every knot, not a target at an instant
    for k in range(1, M - 1):
        p, err = pose(c.Q[:, k])
        if k in targets:
            c.b.constrain(f"EE position k={k}", p - targets[k], 0.0, 0.0, knots=(k,), point=not path)
        elif task.plane:
            c.b.constrain(f"EE plane k={k}", p[2] - p0[2], 0.0, 0.0, knots=(k,))
        if k in orient:
            c.b.constrain(f"EE orientation k={k}", err, 0.0, 0.0, knots=(k,), point=True)
    return targets
