"""Initial points of a solve: the quasi-static guess and the warm start (``docs/DESIGN.md`` §4).

Knot by knot, damped least squares moves the robot (from the previous knot's solution)
so that the stance feet stay put, a swinging foot rises towards its clearance and the EE
follows its targets, linearly interpolated from the start. Velocities are finite
differences; forces and torques then come from static equilibrium at each knot.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from surrogate.errors import EquilibriumInfeasible
from trajopt.model.contacts import scatter_forces
from trajopt.model.equilibrium import static_equilibrium
from trajopt.model.kinematics import frame_positions
from trajopt.model.robots import Robot
from trajopt.transcription.objectives import get_objective

FOOT_WEIGHT = 10.0


def interpolated_ee_targets(targets: dict[int, np.ndarray], p0: np.ndarray, knots: int) -> np.ndarray:
    """(M, 3) EE positions: linear between required knots, starting at ``p0``, held after the last."""
    keys = sorted(k for k in targets if 0 < k < knots)
    anchors = [0, *keys]
    points = [p0, *[targets[k] for k in keys]]
    out = np.empty((knots, 3))
    for k in range(knots):
        if k >= anchors[-1]:
            out[k] = points[-1]
            continue
        i = np.searchsorted(anchors, k, side="right") - 1
        a, b = anchors[i], anchors[i + 1]
        w = (k - a) / (b - a)
        out[k] = (1 - w) * points[i] + w * points[i + 1]
    return out


def _ik_step(robot: Robot, data, q, tasks, damping: float = 1e-6):
    """One damped least-squares step on stacked weighted position tasks ``(frame, target, weight)``."""
    model = robot.model
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    rows, errs = [], []
    ref = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    for frame, target, weight in tasks:
        fid = robot.frame_id(frame)
        rows.append(weight * pin.getFrameJacobian(model, data, fid, ref)[:3])
        errs.append(weight * (target - data.oMf[fid].translation))
    J, e = np.vstack(rows), np.concatenate(errs)
    dq = J.T @ np.linalg.solve(J @ J.T + damping * np.eye(J.shape[0]), e)
    return pin.integrate(model, q, dq), float(np.abs(e).max())


def kinematic_guess(
    robot: Robot,
    q_init: np.ndarray,
    ee_targets: dict[int, np.ndarray],
    stance_of,
    knots: int,
    swing_targets: dict[str, tuple[np.ndarray, int]] | None = None,
    iterations: int = 30,
) -> np.ndarray:
    """(n_q, M) configurations following the interpolated EE targets with the feet fixed.

    ``swing_targets`` maps a foot to ``(position, lift-off knot)``: after lift-off it rises
    linearly to that position at knot M−2. The last knot repeats M−2 (``v_M = 0``).
    """
    data = robot.model.createData()
    feet = robot.spec.contact_frames
    feet0 = dict(zip(feet, frame_positions(robot, data, q_init, feet)))
    p0 = frame_positions(robot, data, q_init, (robot.spec.ee_frame,))[0]
    ee = interpolated_ee_targets(ee_targets, p0, knots)
    lo, hi = robot.model.lowerPositionLimit, robot.model.upperPositionLimit
    j0 = 7 if robot.spec.floating_base else 0
    Q = np.empty((robot.model.nq, knots))
    Q[:, 0] = q = q_init.copy()
    for k in range(1, knots - 1):
        stance = stance_of(k)
        tasks = [(f, feet0[f], FOOT_WEIGHT) for f in stance]
        for f, (target, lift) in (swing_targets or {}).items():
            if f not in stance:
                w = min(1.0, (k - lift + 1) / max(knots - 2 - lift + 1, 1))
                tasks.append((f, feet0[f] + w * (target - feet0[f]), 1.0))
        tasks.append((robot.spec.ee_frame, ee[k], 1.0))
        for _ in range(iterations):
            q, err = _ik_step(robot, data, q, tasks)
            q[j0:] = np.clip(q[j0:], lo[j0:], hi[j0:])
            if err < 1e-8:
                break
        Q[:, k] = q
    Q[:, knots - 1] = Q[:, knots - 2]
    return Q


def _equilibrium_forces(problem, q: np.ndarray, stance: tuple[str, ...]):
    """Torques and all-contact forces of static equilibrium at ``q`` (swing feet 0).

    If the stance alone cannot hold ``q`` still (three feet under the nominal CoM), the
    forces of the full stance are used with the swing feet zeroed: a guess, not a state.
    """
    robot = problem.robot
    contacts = robot.spec.contact_frames
    try:
        eq = static_equilibrium(robot, q, stance, problem.mu, problem.normals[: len(stance)])
    except EquilibriumInfeasible:
        try:
            eq = static_equilibrium(robot, q, contacts, problem.mu, problem.normals)
        except EquilibriumInfeasible:
            eq = static_equilibrium(robot, problem.q_init, contacts, problem.mu, problem.normals)
    full = scatter_forces(contacts, eq.contacts, eq.lam)
    swing = [i for i, c in enumerate(contacts) if c not in stance]
    for i in swing:
        full[3 * i : 3 * i + 3] = 0.0
    return eq.tau, full


def initial_guess(problem) -> np.ndarray:
    """Quasi-static guess: IK along the interpolated EE targets, static-equilibrium ``τ, λ``."""
    robot, task, M, h = problem.robot, problem.task, problem.knots, problem.task.step
    x0 = np.zeros_like(problem.x0)
    contacts = robot.spec.contact_frames
    data = robot.model.createData()
    feet0 = frame_positions(robot, data, problem.q_init, contacts)
    swing = {
        foot: (feet0[contacts.index(foot)] + task.swing_clearance * task.normal(), task.knot(at))
        for foot, at in task.swing
    }
    Q = kinematic_guess(robot, problem.q_init, problem.ee_targets, problem.stance, M, swing)
    V = np.zeros((robot.model.nv, M))
    for k in range(M - 2):
        V[:, k + 1] = pin.difference(robot.model, Q[:, k], Q[:, k + 1]) / h
    problem.pack(x0, "q", Q)
    problem.pack(x0, "v", V)
    tau = np.zeros((robot.nj, M - 1))
    lam = np.zeros((3 * len(contacts), M - 1))
    for k in range(M - 1):
        tau[:, k], lam[:, k] = _equilibrium_forces(problem, Q[:, k], problem.stance(k))
    problem.pack(x0, "tau", tau)
    problem.pack(x0, "lam", lam)
    if "footholds" in problem.layout:
        mid = 0.5 * (problem.unpack(problem.lbx, "footholds") + problem.unpack(problem.ubx, "footholds"))
        problem.pack(x0, "footholds", mid)
    return np.clip(x0, problem.lbx, problem.ubx)


SHARED_BLOCKS = ("q", "v", "tau", "lam", "footholds")
"""Variable blocks every objective has (footholds where the task frees them)."""


def warm_start(problem, previous) -> np.ndarray:
    """Initial point from a previous solve of the same task; the objective completes its own variables."""
    objective = get_objective(problem.objective)
    x0 = initial_guess(problem)
    for name in SHARED_BLOCKS:
        if name in problem.layout and name in previous.blocks:
            problem.pack(x0, name, previous.blocks[name])
    x0 = objective.warm_start(problem, previous, x0)
    return objective.complete(problem, np.clip(x0, problem.lbx, problem.ubx))


def cold_start(problem) -> np.ndarray:
    """Initial point without a previous solve: the guess, completed by the objective."""
    return get_objective(problem.objective).complete(problem, initial_guess(problem))
