"""Re-check a planned trajectory with numeric Pinocchio and evaluate its exact SUF (SPEC §4).

Nothing here uses the transcription's CasADi functions: defects come from ``pin.rnea``,
a one-step re-simulation from ``pin.aba``, limits and pyramids from the numeric models,
and the SUF at every knot from :class:`~trajopt.suf.SufBatchSolver`. These are the
numbers that are reported, never the optimiser's internal ρ.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from trajopt.friction import contact_pyramids
from trajopt.kinematics import frame_positions, stance_jacobians
from trajopt.problem import TrajOptProblem
from trajopt.state import make_state
from trajopt.suf import SufBatchSolver


@dataclass
class Validation:
    """Pinocchio-measured errors of a trajectory and its post-hoc SUF profile."""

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
    suf: np.ndarray
    """Exact affine SUF [N] at knots 0 … M−2 (NaN where the solver did not converge)."""
    suf_status: list[str] = field(default_factory=list)
    suf_results: list = field(default_factory=list, repr=False)
    """The :class:`~trajopt.suf.AffineSufResult` of every knot (iterations, residuals, ...)."""
    states: list = field(default_factory=list, repr=False)
    """The :class:`~trajopt.state.StanceState` of knots 0 … M−2 (e.g. for ρ*, SPEC §3.2)."""

    @property
    def suf_stats(self) -> dict[str, float]:
        """Min, mean and max of the SUF profile."""
        ok = self.suf[np.isfinite(self.suf)]
        if not ok.size:
            return {"min": float("nan"), "mean": float("nan"), "max": float("nan")}
        return {"min": float(ok.min()), "mean": float(ok.mean()), "max": float(ok.max())}

    def as_dict(self) -> dict:
        """JSON-ready summary."""
        return {
            "dynamics_defect": self.dynamics_defect,
            "configuration_defect": self.configuration_defect,
            "resimulation_gap": self.resimulation_gap,
            "limit_violation": self.limit_violation,
            "pyramid_violation": self.pyramid_violation,
            "foot_drift": self.foot_drift,
            "ee_error": self.ee_error,
            "suf": self.suf_stats,
            "suf_failed_knots": int(np.sum(~np.isfinite(self.suf))),
        }


def validate(problem: TrajOptProblem, traj: dict[str, np.ndarray]) -> Validation:
    """Check ``traj`` (blocks of a solution) against the task with Pinocchio."""
    robot, M, h = problem.robot, problem.knots, problem.task.step
    model, data = robot.model, robot.model.createData()
    Q, V, T, L = traj["q"], traj["v"], traj["tau"], traj["lam"]
    contacts = robot.spec.contact_frames
    nb = robot.n_base
    dyn = cfg = gap = pyr = 0.0
    states = []
    for k in range(M - 1):
        stance = problem.stance(k)
        rows = [3 * contacts.index(c) + r for c in stance for r in range(3)]
        lam = L[rows, k]
        J_s = stance_jacobians(robot, data, Q[:, k], stance, robot.spec.ee_frame).J_s
        generalised = np.r_[np.zeros(nb), T[:, k]] + J_s.T @ lam
        a = (V[:, k + 1] - V[:, k]) / h
        dyn = max(dyn, np.abs(pin.rnea(model, data, Q[:, k], V[:, k], a) - generalised).max())
        cfg = max(
            cfg,
            np.abs(pin.difference(model, pin.integrate(model, Q[:, k], h * V[:, k + 1]), Q[:, k + 1])).max(),
        )
        v_sim = V[:, k] + h * pin.aba(model, data, Q[:, k], V[:, k], generalised)
        gap = max(gap, np.abs(v_sim - V[:, k + 1]).max())
        normals = problem.normals[: len(stance)]
        if stance:
            P = contact_pyramids(Q[:, k], robot.spec.floating_base, normals, problem.mu)
            pyr = max(pyr, float(np.einsum("cfk,ck->cf", P, lam.reshape(-1, 3)).max()))
        states.append(make_state(robot, Q[:, k], T[:, k], lam, stance, problem.mu, normals))
    lo, hi = model.lowerPositionLimit, model.upperPositionLimit
    j0 = 7 if nb else 0
    limits = {
        "q": float(max(0.0, (lo[j0:, None] - Q[j0:]).max(), (Q[j0:] - hi[j0:, None]).max())),
        "v": float(max(0.0, (np.abs(V[nb:]) - model.velocityLimit[nb:, None]).max())),
        "tau": float(max(0.0, (np.abs(T) - robot.tau_max[:, None]).max())),
    }
    drift = 0.0
    for c in contacts:
        knots = [k for k in range(M - 1) if c in problem.stance(k)]
        if knots:
            p = np.array([frame_positions(robot, data, Q[:, k], (c,))[0] for k in knots])
            drift = max(drift, float(np.linalg.norm(p - p[0], axis=1).max()))
    ee = 0.0
    for k, target in problem.ee_targets.items():
        ee = max(
            ee,
            float(np.linalg.norm(frame_positions(robot, data, Q[:, k], (robot.spec.ee_frame,))[0] - target)),
        )
    results = SufBatchSolver(robot).solve_many(states)
    return Validation(
        dynamics_defect=float(dyn), configuration_defect=float(cfg), resimulation_gap=float(gap),
        limit_violation=limits, pyramid_violation=pyr, foot_drift=drift, ee_error=ee,
        suf=np.array([r.rho for r in results]), suf_status=[r.status for r in results],
        suf_results=results, states=states,
    )  # fmt: skip
