"""Compiled stance IK: damped least squares unrolled in one CasADi function, with a stagnation stop.

With the base pose fixed, each foot and the gripper is moved by its own limb's joints, so the
stacked Jacobian is block-diagonal by limb. One call of :attr:`CompiledIK.function` runs
``UNROLLED`` DLS iterations, each a 3 × 3 solve per limb and a clip to the joint limits, and
returns the largest remaining position error; :meth:`CompiledIK.solve` repeats calls until the
error is below ``tol`` or stops falling. Kinematics are :class:`~trajopt.model.symbolic.SymbolicRobot`'s
(tested against Pinocchio). Limbs that share joints are solved as one block.

The same call also returns the gripper limb's Jacobian at the result (the next step's null
space). The ρ_best network is not compiled in: NumPy's batched products evaluate it faster
than CasADi's scalar virtual machine (``bench/NOTES.md`` §rl_step).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from surrogate.errors import InvalidConfig
from trajopt.model.robots import Robot
from trajopt.model.symbolic import SymbolicRobot

UNROLLED = 3
"""DLS iterations per call (a step's warm start reaches ~1e-11 m in three)."""
DAMPING = 1e-6
"""DLS damping ``ε`` of ``Jᵀ(JJᵀ + εI)⁻¹e``."""
STAGNATION = 0.5
"""A call must divide the error by at least 1/this to be followed by another."""


def _blocks(robot: Robot, frames: tuple[str, ...]) -> list[tuple[list[int], np.ndarray]]:
    """Groups of frame indices whose limbs share no joint, each with the union of their joints."""
    groups: list[tuple[list[int], set[int]]] = []
    for i, f in enumerate(frames):
        joints = set(robot.limb_joints(f))
        touching = [g for g in groups if g[1] & joints]
        for g in touching:
            groups.remove(g)
        groups.append(([i] + [k for g in touching for k in g[0]], joints.union(*(g[1] for g in touching))))
    return [(sorted(ids), np.array(sorted(joints))) for ids, joints in groups]


@dataclass(frozen=True)
class IKResult:
    """Joints after IK, the largest remaining position error [m], and how many compiled calls ran."""

    q: np.ndarray
    residual: float
    calls: int
    arm_jacobian: np.ndarray
    """(3, n_arm) linear Jacobian of the gripper on its limb's joints at ``q``."""


class CompiledIK:
    """Feet on their footholds and the gripper on its target, for a robot with a floating base."""

    def __init__(self, robot: Robot):
        if not robot.spec.floating_base:
            raise InvalidConfig(
                f"stance IK moves the limbs of a floating base; {robot.name} has a fixed base"
            )
        self.robot = robot
        self.frames = (*robot.spec.contact_frames, robot.spec.ee_frame)
        sym = SymbolicRobot(robot)
        nq, nb = robot.model.nq, 7
        lo, hi = robot.model.lowerPositionLimit[nb:], robot.model.upperPositionLimit[nb:]
        blocks = _blocks(robot, self.frames)
        q0, targets = ca.SX.sym("q", nq), ca.SX.sym("targets", 3 * len(self.frames))

        def errors(q, placements):
            return [
                targets[3 * i : 3 * i + 3] - sym.frame_placement(q, f)[1] for i, f in enumerate(self.frames)
            ]

        def iterate(q):
            placements = sym.placements(q)
            e = errors(q, placements)
            update = ca.SX.zeros(nq - nb)
            for ids, joints in blocks:
                J = ca.vertcat(
                    *[sym.frame_jacobian(q, self.frames[i], placements)[:, 6 + joints] for i in ids]
                )
                eb = ca.vertcat(*[e[i] for i in ids])
                step = J.T @ ca.solve(J @ J.T + DAMPING * ca.SX.eye(J.shape[0]), eb)
                for k, j in enumerate(joints):
                    update[int(j)] = step[k]
            return ca.vertcat(q[:nb], ca.fmin(ca.fmax(q[nb:] + update, lo), hi))

        q = q0
        for _ in range(UNROLLED):
            q = iterate(q)
        residual = ca.mmax(ca.fabs(ca.vertcat(*errors(q, sym.placements(q)))))
        arm = np.array(robot.limb_joints(robot.spec.ee_frame))
        self.arm_columns = nb + arm
        """Indices into ``q`` of the gripper's limb."""
        J_arm = sym.frame_jacobian(q0, robot.spec.ee_frame)[:, robot.n_base + arm]
        self.arm_jacobian = ca.Function("ee_arm_jacobian", [q0], [J_arm])
        self.function = ca.Function("stance_ik", [q0, targets], [q, residual, self.arm_jacobian(q)])

    def solve(self, q: np.ndarray, targets: np.ndarray, tol: float = 1e-9, max_calls: int = 8) -> IKResult:
        """Repeat the compiled iterations from ``q`` until the error is below ``tol`` or stagnates."""
        previous = np.inf
        for calls in range(1, max_calls + 1):  # noqa: B007 (returned)
            out, res, J = self.function(q, targets)
            q, residual = np.asarray(out).ravel(), float(res)
            if residual < tol or residual > STAGNATION * previous:
                break
            previous = residual
        return IKResult(q, residual, calls, np.asarray(J))

    def arm_null_space(self, q: np.ndarray, dims: int, jacobian: np.ndarray | None = None) -> np.ndarray:
        """``(n_arm, dims)`` joint motions of the gripper's limb that leave its position still.

        The right singular vectors of the gripper's linear Jacobian (``jacobian``, else
        evaluated at ``q``) with the smallest singular values, signs fixed so that each
        column's largest entry is positive (deterministic).
        """
        J = np.asarray(self.arm_jacobian(q)) if jacobian is None else jacobian
        _, _, Vt = np.linalg.svd(J)
        basis = Vt[-dims:].T if dims else np.zeros((len(self.arm_columns), 0))
        signs = np.sign(basis[np.argmax(np.abs(basis), axis=0), np.arange(basis.shape[1])])
        return basis * np.where(signs == 0, 1.0, signs)
