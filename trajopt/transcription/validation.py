"""Re-check a trajectory with numeric Pinocchio (``docs/DESIGN.md`` §4).

Nothing here uses the transcription's CasADi functions: defects come from ``pin.rnea``,
a one-step re-simulation from ``pin.aba``, limits and pyramids from the numeric models.
The SUF of every knot is :func:`~trajopt.transcription.judge.judge`'s job.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from trajopt.model.friction import contact_pyramids
from trajopt.model.kinematics import frame_positions, stance_jacobians
from trajopt.model.robots import Robot
from trajopt.transcription.trajectory import Trajectory


@dataclass(frozen=True)
class Validation:
    """Pinocchio-measured errors of a trajectory."""

    dynamics_defect: float
    """max |rnea(q_k, v_k, v̇_k) − J_sᵀλ_k − Sᵀτ_k| [N, N·m]."""
    configuration_defect: float
    """max ‖q_{k+1} ⊖ (q_k ⊕ h v_{k+1})‖."""
    resimulation_gap: float
    """max |v_k + h·ABA(q_k, v_k, Sᵀτ_k + J_sᵀλ_k) − v_{k+1}| [m/s, rad/s]: one-step re-simulation."""
    limit_violation: dict[str, float]
    pyramid_violation: float
    """max a·λ over all pyramid rows of stance feet [N] (≤ 0 is inside)."""
    foot_drift: float
    """max distance [m] of a stance foot from its position at the first knot of its stance."""
    ee_error: float
    """max distance [m] of the EE from its required positions."""

    def as_dict(self) -> dict:
        """JSON-ready summary."""
        return dict(self.__dict__)


def validate(robot: Robot, traj: Trajectory, ee_targets: dict[int, np.ndarray] | None = None) -> Validation:
    """Check ``traj`` with Pinocchio; ``ee_targets`` are the required EE positions by knot."""
    model, data = robot.model, robot.model.createData()
    M, h, nb = traj.knots, traj.step, robot.n_base
    dyn = cfg = gap = pyr = 0.0
    for k in range(M - 1):
        state = traj.state(robot, k)
        J_s = stance_jacobians(robot, data, state.q, state.contacts, robot.spec.ee_frame).J_s
        generalised = np.r_[np.zeros(nb), state.tau] + J_s.T @ state.lam
        q, v, v1 = traj.q[k], traj.v[k], traj.v[k + 1]
        dyn = max(dyn, np.abs(pin.rnea(model, data, q, v, (v1 - v) / h) - generalised).max())
        step = pin.difference(model, pin.integrate(model, q, h * v1), traj.q[k + 1])
        cfg = max(cfg, np.abs(step).max())
        v_sim = v + h * pin.aba(model, data, q, v, generalised)
        gap = max(gap, np.abs(v_sim - v1).max())
        if state.contacts:
            P = contact_pyramids(q, robot.spec.floating_base, state.normals, state.mu)
            pyr = max(pyr, float(np.einsum("cfk,ck->cf", P, state.lam.reshape(-1, 3)).max()))
    lo, hi = model.lowerPositionLimit, model.upperPositionLimit
    j0 = 7 if nb else 0
    Q, V, T = traj.q.T, traj.v.T, traj.tau.T
    limits = {
        "q": float(max(0.0, (lo[j0:, None] - Q[j0:]).max(), (Q[j0:] - hi[j0:, None]).max())),
        "v": float(max(0.0, (np.abs(V[nb:]) - model.velocityLimit[nb:, None]).max())),
        "tau": float(max(0.0, (np.abs(T) - robot.tau_max[:, None]).max())),
    }
    drift = 0.0
    for i, c in enumerate(traj.contacts):
        knots = np.flatnonzero(traj.stance[:, i])
        if knots.size:
            p = np.array([frame_positions(robot, data, traj.q[k], (c,))[0] for k in knots])
            drift = max(drift, float(np.linalg.norm(p - p[0], axis=1).max()))
    ee = 0.0
    for k, target in (ee_targets or {}).items():
        p = frame_positions(robot, data, traj.q[k], (robot.spec.ee_frame,))[0]
        ee = max(ee, float(np.linalg.norm(p - target)))
    return Validation(float(dyn), float(cfg), float(gap), limits, pyr, drift, ee)
