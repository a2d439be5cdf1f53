"""Symbolic (CasADi SX) dynamics and kinematics translated from a Pinocchio model (DESIGN §1).

The PyPI ``pin`` wheel has no ``pinocchio.casadi``; this module re-implements, in CasADi
expressions, the few algorithms the transcription needs: one-pass RNEA with accelerations
(Featherstone, Pinocchio's conventions: motions and forces ``(linear, angular)`` in joint
frames, gravity as the universe's acceleration), frame placements, world-aligned linear
Jacobians and the configuration-manifold update ``q ⊕ v``. Every quantity is tested
against Pinocchio. Expressions are SX, so exact Hessians come from CasADi's AD.
Supported joints: free-flyer (root only) and revolute about x, y, z or any fixed axis.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from surrogate.errors import InvalidConfig, UnsupportedModel
from surrogate.quaternion import quat_to_matrix_sym
from trajopt.model.robots import Robot
from trajopt.model.spatial_sym import (
    act_force,
    axis_rotation,
    exp6_translation,
    force_cross,
    inv_act_motion,
    motion_cross,
    quat_exp,
    quat_multiply,
    skew,
    skew_np,
)

_AXES = {"JointModelRX": (1.0, 0.0, 0.0), "JointModelRY": (0.0, 1.0, 0.0), "JointModelRZ": (0.0, 0.0, 1.0)}


@dataclass(frozen=True)
class _Joint:
    parent: int
    kind: str  # "freeflyer" | "revolute"
    axis: np.ndarray
    R0: np.ndarray  # placement in the parent joint frame
    p0: np.ndarray
    idx_q: int
    idx_v: int
    mass: float
    com: np.ndarray
    inertia: np.ndarray  # rotational inertia about the com


def _joints(robot: Robot) -> list[_Joint]:
    model = robot.model
    out = []
    for jid in range(1, model.njoints):
        joint = model.joints[jid]
        name = joint.shortname()
        if name == "JointModelFreeFlyer":
            if model.parents[jid] != 0:
                raise UnsupportedModel("a free-flyer is supported only as the root joint")
            kind, axis = "freeflyer", np.zeros(3)
        elif name in _AXES:
            kind, axis = "revolute", np.array(_AXES[name])
        elif name == "JointModelRevoluteUnaligned":
            kind, axis = "revolute", np.array(joint.extract().axis)
        else:
            raise UnsupportedModel(f"joint type {name} of {model.names[jid]} is not supported")
        place, inertia = model.jointPlacements[jid], model.inertias[jid]
        out.append(
            _Joint(
                parent=model.parents[jid],
                kind=kind,
                axis=axis,
                R0=np.array(place.rotation),
                p0=np.array(place.translation),
                idx_q=joint.idx_q,
                idx_v=joint.idx_v,
                mass=float(inertia.mass),
                com=np.array(inertia.lever),
                inertia=np.array(inertia.inertia),
            )  # fmt: skip
        )
    return out


def _inertia_times(j: _Joint, v, w):
    f = j.mass * (v - ca.cross(ca.DM(j.com), w))
    return f, ca.DM(j.inertia) @ w + ca.cross(ca.DM(j.com), f)


class SymbolicRobot:
    """CasADi functions of one robot: ``rnea``, ``frame_position``, ``frame_jacobian``, ``integrate``.

    Each method returns SX expressions of its SX (or MX) arguments; ``function(name)``
    wraps the common ones in named ``casadi.Function`` objects.
    """

    def __init__(self, robot: Robot):
        self.robot = robot
        self.nq, self.nv = robot.model.nq, robot.model.nv
        self._joints = _joints(robot)
        self._gravity = np.array(robot.model.gravity.linear)

    # -- kinematics -----------------------------------------------------------------
    def _joint_transform(self, j: _Joint, q):
        if j.kind == "freeflyer":
            quat = q[j.idx_q + 3 : j.idx_q + 7]
            return quat_to_matrix_sym(quat), q[j.idx_q : j.idx_q + 3]
        return axis_rotation(j.axis, q[j.idx_q]), ca.DM.zeros(3)

    def placements(self, q):
        """World placements ``(R, p)`` of every joint (index 0 is the universe)."""
        out = [(ca.DM.eye(3), ca.DM.zeros(3))]
        for j in self._joints:
            RJ, pJ = self._joint_transform(j, q)
            R_li = ca.DM(j.R0) @ RJ
            p_li = ca.DM(j.p0) + ca.DM(j.R0) @ pJ
            R_par, p_par = out[j.parent]
            out.append((R_par @ R_li, p_par + R_par @ p_li))
        return out

    def frame_placement(self, q, frame: str):
        """World rotation and position of a frame."""
        f = self.robot.model.frames[self.robot.frame_id(frame)]
        R_j, p_j = self.placements(q)[f.parentJoint]
        return R_j @ ca.DM(np.array(f.placement.rotation)), p_j + R_j @ ca.DM(
            np.array(f.placement.translation)
        )

    def frame_position(self, q, frame: str):
        """World position of a frame."""
        return self.frame_placement(q, frame)[1]

    def frame_jacobian(self, q, frame: str, placements=None):
        """(3, n_v) linear Jacobian of a frame, ``LOCAL_WORLD_ALIGNED`` (DESIGN §1)."""
        model = self.robot.model
        f = model.frames[self.robot.frame_id(frame)]
        placements = placements or self.placements(q)
        R_j, p_j = placements[f.parentJoint]
        p_f = p_j + R_j @ ca.DM(np.array(f.placement.translation))
        cols = [ca.DM.zeros(3, 1)] * self.nv
        for jid in model.supports[f.parentJoint].tolist()[1:]:
            j = self._joints[jid - 1]
            R, p = placements[jid]
            if j.kind == "freeflyer":
                lin = R
                ang = -skew(p_f - p) @ R
                for k in range(3):
                    cols[j.idx_v + k] = lin[:, k]
                    cols[j.idx_v + 3 + k] = ang[:, k]
            else:
                axis = R @ ca.DM(j.axis)
                cols[j.idx_v] = ca.cross(axis, p_f - p)
        return ca.horzcat(*cols)

    def contact_jacobian(self, q, contacts: tuple[str, ...], placements=None):
        """(3 n_c, n_v) stacked linear Jacobians of the contact frames (``J_s``)."""
        placements = placements or self.placements(q)
        rows = [self.frame_jacobian(q, c, placements) for c in contacts]
        return ca.vertcat(*rows) if rows else ca.SX.zeros(0, self.nv)

    # -- dynamics -------------------------------------------------------------------
    def rnea(self, q, v, a):
        """Generalised forces ``M(q) a + h(q, v)`` (one pass, Pinocchio's ``rnea``)."""
        n = len(self._joints) + 1
        vel = [(ca.DM.zeros(3), ca.DM.zeros(3))] * n
        acc = [(ca.DM(-self._gravity), ca.DM.zeros(3))] * n
        R_li, p_li = [None] * n, [None] * n
        forces = [None] * n
        for i, j in enumerate(self._joints, start=1):
            RJ, pJ = self._joint_transform(j, q)
            R_li[i] = ca.DM(j.R0) @ RJ
            p_li[i] = ca.DM(j.p0) + ca.DM(j.R0) @ pJ
            if j.kind == "freeflyer":
                vJ, wJ = v[j.idx_v : j.idx_v + 3], v[j.idx_v + 3 : j.idx_v + 6]
                aJ, bJ = a[j.idx_v : j.idx_v + 3], a[j.idx_v + 3 : j.idx_v + 6]
            else:
                axis = ca.DM(j.axis)
                vJ, wJ = ca.DM.zeros(3), axis * v[j.idx_v]
                aJ, bJ = ca.DM.zeros(3), axis * a[j.idx_v]
            pv, pw = inv_act_motion(R_li[i], p_li[i], *vel[j.parent])
            pa, pb = inv_act_motion(R_li[i], p_li[i], *acc[j.parent])
            vi, wi = pv + vJ, pw + wJ
            # a_i = X a_parent + S q̈ + v_i × (S q̇)
            ai = pa + aJ + ca.cross(wi, vJ) + ca.cross(vi, wJ)
            bi = pb + bJ + ca.cross(wi, wJ)
            vel[i], acc[i] = (vi, wi), (ai, bi)
            If, In = _inertia_times(j, ai, bi)
            Iv, Iw = _inertia_times(j, vi, wi)
            forces[i] = (If + ca.cross(wi, Iv), In + ca.cross(wi, Iw) + ca.cross(vi, Iv))
        tau = [None] * self.nv
        for i in range(n - 1, 0, -1):
            j = self._joints[i - 1]
            f, m = forces[i]
            if j.kind == "freeflyer":
                for k in range(3):
                    tau[j.idx_v + k] = f[k]
                    tau[j.idx_v + 3 + k] = m[k]
            else:
                tau[j.idx_v] = ca.dot(ca.DM(j.axis), m)
            if j.parent > 0:
                pf, pm = act_force(R_li[i], p_li[i], f, m)
                forces[j.parent] = (forces[j.parent][0] + pf, forces[j.parent][1] + pm)
        return ca.vertcat(*tau)

    def aba(self, q, v, tau):
        """Forward dynamics ``M(q)⁻¹ (τ − h(q, v))`` by the articulated-body algorithm (``pin.aba``)."""
        n = len(self._joints) + 1
        X_inv, S, vel, bias, IA, pA = [None] * n, [None] * n, [None] * n, [None] * n, [None] * n, [None] * n
        vel[0] = ca.DM.zeros(6)
        for i, j in enumerate(self._joints, start=1):
            RJ, pJ = self._joint_transform(j, q)
            R = ca.DM(j.R0) @ RJ
            p = ca.DM(j.p0) + ca.DM(j.R0) @ pJ
            X_inv[i] = ca.vertcat(ca.horzcat(R.T, -R.T @ skew(p)), ca.horzcat(ca.DM.zeros(3, 3), R.T))
            if j.kind == "freeflyer":
                S[i] = ca.DM.eye(6)
                vJ = v[j.idx_v : j.idx_v + 6]
            else:
                S[i] = ca.vertcat(ca.DM.zeros(3), ca.DM(j.axis))
                vJ = S[i] * v[j.idx_v]
            vi = X_inv[i] @ vel[j.parent] + vJ
            vel[i] = vi
            bias[i] = motion_cross(vi, vJ)
            c = skew_np(j.com)
            I6 = np.block([[j.mass * np.eye(3), -j.mass * c], [j.mass * c, j.inertia - j.mass * c @ c]])
            IA[i] = ca.DM(I6)
            pA[i] = force_cross(vi, IA[i] @ vi)
        U, D_inv, u = [None] * n, [None] * n, [None] * n
        for i in range(n - 1, 0, -1):
            j = self._joints[i - 1]
            taui = tau[j.idx_v : j.idx_v + 6] if j.kind == "freeflyer" else tau[j.idx_v]
            U[i] = IA[i] @ S[i]
            D = S[i].T @ U[i]
            D_inv[i] = ca.inv(D) if j.kind == "freeflyer" else 1.0 / D
            u[i] = taui - S[i].T @ pA[i]
            if j.parent > 0:
                Ia = IA[i] - U[i] @ D_inv[i] @ U[i].T
                pa = pA[i] + Ia @ bias[i] + U[i] @ (D_inv[i] @ u[i])
                IA[j.parent] = IA[j.parent] + X_inv[i].T @ Ia @ X_inv[i]
                pA[j.parent] = pA[j.parent] + X_inv[i].T @ pa
        acc = [None] * n
        acc[0] = ca.vertcat(ca.DM(-self._gravity), ca.DM.zeros(3))
        qdd = [None] * self.nv
        for i, j in enumerate(self._joints, start=1):
            a_i = X_inv[i] @ acc[j.parent] + bias[i]
            ddq = D_inv[i] @ (u[i] - U[i].T @ a_i)
            acc[i] = a_i + S[i] @ ddq
            if j.kind == "freeflyer":
                for k in range(6):
                    qdd[j.idx_v + k] = ddq[k]
            else:
                qdd[j.idx_v] = ddq
        return ca.vertcat(*qdd)

    def integrate(self, q, v):
        """``q ⊕ v``: free-flyer by the SE(3) exponential (as Pinocchio), joints by addition."""
        parts = []
        for j in self._joints:
            if j.kind == "freeflyer":
                p, quat = q[j.idx_q : j.idx_q + 3], q[j.idx_q + 3 : j.idx_q + 7]
                lin, ang = v[j.idx_v : j.idx_v + 3], v[j.idx_v + 3 : j.idx_v + 6]
                parts += [
                    p + quat_to_matrix_sym(quat) @ exp6_translation(lin, ang),
                    quat_multiply(quat, quat_exp(ang)),
                ]
            else:
                parts.append(q[j.idx_q] + v[j.idx_v])
        return ca.vertcat(*parts)

    def function(self, name: str, frame: str | None = None) -> ca.Function:
        """A named ``casadi.Function``: ``rnea``, ``integrate``, ``position`` or ``jacobian``."""
        q, v, a = ca.SX.sym("q", self.nq), ca.SX.sym("v", self.nv), ca.SX.sym("a", self.nv)
        if name == "rnea":
            return ca.Function("rnea", [q, v, a], [self.rnea(q, v, a)], ["q", "v", "a"], ["tau"])
        if name == "aba":
            return ca.Function("aba", [q, v, a], [self.aba(q, v, a)], ["q", "v", "tau"], ["a"])
        if name == "integrate":
            return ca.Function("integrate", [q, v], [self.integrate(q, v)], ["q", "v"], ["q_next"])
        if name == "position":
            return ca.Function(f"pos_{frame}", [q], [self.frame_position(q, frame)], ["q"], ["p"])
        if name == "jacobian":
            return ca.Function(f"jac_{frame}", [q], [self.frame_jacobian(q, frame)], ["q"], ["J"])
        raise InvalidConfig(f"unknown function {name!r}; choose rnea, aba, integrate, position or jacobian")
