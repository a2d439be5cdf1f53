"""Random static stances around the nominal one, on flat or sloped ground (DESIGN §1–2).

A floating-base stance is the nominal stance rotated onto a (possibly sloped) ground plane,
with its base pose and arm joints perturbed; the legs are then solved by inverse kinematics
so the feet stay on the plane. Forces and torques come from :func:`static_equilibrium`.
Only states within joint and torque limits are kept; rejections are counted by reason.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from surrogate.errors import EquilibriumInfeasible, InvalidConfig
from trajopt.model.equilibrium import static_equilibrium
from trajopt.model.friction import slope_normal
from trajopt.model.kinematics import frame_positions
from trajopt.model.robots import Robot
from trajopt.model.state import StanceState


@dataclass(frozen=True)
class StanceSamplerConfig:
    """Ranges of the stance sampler; every draw is uniform in its range."""

    joint_noise: float = 0.3
    """Half-range [rad] of the perturbation of the non-leg joints (the whole arm if fixed base)."""
    base_height: tuple[float, float] = (-0.08, 0.04)
    """Offset [m] of the base height from nominal, along the ground normal."""
    base_roll: float = 0.15
    """Half-range [rad] of the base roll relative to the ground."""
    base_pitch: float = 0.15
    """Half-range [rad] of the base pitch relative to the ground."""
    base_yaw: float = np.pi
    """Half-range [rad] of the base yaw (the SUF on flat ground does not depend on it)."""
    foot_xy_noise: float = 0.03
    """Half-range [m] of each foot's shift on the ground plane."""
    sloped_fraction: float = 0.5
    """Share of stances on a slope; the rest are on flat ground."""
    max_slope_deg: float = 30.0
    """Largest slope; sloped stances draw uniformly in (0, max_slope_deg]."""
    mu: tuple[float, float] = (0.5, 1.0)
    """Range of the friction coefficient."""
    lifted_fraction: float = 0.0
    """Share of stances with one random foot lifted (three contacts)."""
    foot_lift: float = 0.08
    """Height [m] of a lifted foot above the ground."""

    def __post_init__(self) -> None:
        if not 0 <= self.sloped_fraction <= 1 or not 0 <= self.lifted_fraction <= 1:
            raise InvalidConfig("sloped_fraction and lifted_fraction are shares in [0, 1]")
        if not 0 <= self.max_slope_deg < 90:
            raise InvalidConfig("max_slope_deg must be in [0, 90)")
        if not 0 < self.mu[0] <= self.mu[1]:
            raise InvalidConfig("mu range must satisfy 0 < low <= high")


@dataclass(frozen=True)
class SampledStance:
    """A kept stance and the terrain it was drawn on."""

    state: StanceState
    slope_deg: float
    heading: float


@dataclass
class SamplerStats:
    """How many draws were tried, kept, and rejected for each reason."""

    tried: int = 0
    kept: int = 0
    rejected: Counter = field(default_factory=Counter)


def _rot_z(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def ground_rotation(slope: float, heading: float) -> np.ndarray:
    """Rotation taking world z to :func:`slope_normal` (``slope``, ``heading``)."""
    axis = np.array([np.sin(heading), -np.cos(heading), 0.0])
    return pin.exp3(axis * slope)


def _leg_ik(robot: Robot, data: pin.Data, q: np.ndarray, feet, targets, iters: int = 40):
    """Move each leg's joints so its foot reaches its target; returns (q, max error)."""
    model = robot.model
    cols = [robot.n_base + np.array(robot.limb_joints(f)) for f in feet]
    ids = [robot.frame_id(f) for f in feet]
    ref = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    err = np.inf
    for _ in range(iters):
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        errors = [t - data.oMf[i].translation for t, i in zip(targets, ids)]
        err = max(np.linalg.norm(e) for e in errors)
        if err < 1e-7:
            break
        dq = np.zeros(model.nv)
        for fid, col, e in zip(ids, cols, errors):
            J = pin.getFrameJacobian(model, data, fid, ref)[:3, col]
            dq[col] = J.T @ np.linalg.solve(J @ J.T + 1e-8 * np.eye(3), e)
        q = pin.integrate(model, q, dq)
    return q, err


def _within_position_limits(robot: Robot, q: np.ndarray) -> bool:
    lo, hi = robot.model.lowerPositionLimit, robot.model.upperPositionLimit
    j = 7 if robot.spec.floating_base else 0
    return bool(np.all(q[j:] >= lo[j:] - 1e-9) and np.all(q[j:] <= hi[j:] + 1e-9))


def _perturb_free_joints(robot: Robot, q: np.ndarray, rng, half_range: float) -> np.ndarray:
    leg = {i for f in robot.spec.contact_frames for i in robot.limb_joints(f)}
    free = [i for i in range(robot.nj) if i not in leg]
    q = q.copy()
    offset = 7 if robot.spec.floating_base else 0
    lo, hi = robot.model.lowerPositionLimit, robot.model.upperPositionLimit
    for i in free:  # all joints of these robots are 1-DoF
        k = offset + i
        q[k] = np.clip(q[k] + rng.uniform(-half_range, half_range), lo[k], hi[k])
    return q


def _draw_floating(robot: Robot, data, rng, cfg: StanceSamplerConfig):
    slope = np.deg2rad(rng.uniform(0, cfg.max_slope_deg)) if rng.random() < cfg.sloped_fraction else 0.0
    heading = rng.uniform(-np.pi, np.pi)
    normal = slope_normal(slope, heading)
    frame = ground_rotation(slope, heading) @ _rot_z(rng.uniform(-cfg.base_yaw, cfg.base_yaw))
    q0 = robot.q_nominal
    feet = robot.spec.contact_frames
    nominal_feet = frame_positions(robot, data, q0, feet)
    nominal_feet[:, 2] = 0.0
    shifts = rng.uniform(-cfg.foot_xy_noise, cfg.foot_xy_noise, size=(len(feet), 2))
    targets = (nominal_feet + np.c_[shifts, np.zeros(len(feet))]) @ frame.T
    lifted = int(rng.integers(len(feet))) if rng.random() < cfg.lifted_fraction else None
    if lifted is not None:
        targets[lifted] += cfg.foot_lift * normal
    q = _perturb_free_joints(robot, q0, rng, cfg.joint_noise)
    roll, pitch = rng.uniform(-cfg.base_roll, cfg.base_roll), rng.uniform(-cfg.base_pitch, cfg.base_pitch)
    base_rot = frame @ pin.rpy.rpyToMatrix(roll, pitch, 0.0)
    base_pos = frame @ (q0[:3] + np.array([0.0, 0.0, rng.uniform(*cfg.base_height)]))
    q[:7] = pin.SE3ToXYZQUAT(pin.SE3(base_rot, base_pos))
    q, err = _leg_ik(robot, data, q, feet, targets)
    contacts = tuple(f for c, f in enumerate(feet) if c != lifted)
    return q, err, contacts, normal, slope, heading


def sample_stances(
    robot: Robot,
    n: int,
    rng: np.random.Generator,
    config: StanceSamplerConfig | None = None,
    max_tries: int | None = None,
) -> tuple[list[SampledStance], SamplerStats]:
    """Draw ``n`` valid static stances (fewer if ``max_tries`` draws run out)."""
    cfg = config or StanceSamplerConfig()
    data = robot.model.createData()
    stats = SamplerStats()
    out: list[SampledStance] = []
    max_tries = max_tries if max_tries is not None else 50 * n
    while len(out) < n and stats.tried < max_tries:
        stats.tried += 1
        mu = rng.uniform(*cfg.mu)
        if robot.spec.floating_base:
            q, err, contacts, normal, slope, heading = _draw_floating(robot, data, rng, cfg)
            if err > 1e-6:
                stats.rejected["leg IK"] += 1
                continue
        else:
            q = _perturb_free_joints(robot, robot.q_nominal, rng, cfg.joint_noise)
            contacts, normal, slope, heading = (), np.array([0.0, 0.0, 1.0]), 0.0, 0.0
        if not _within_position_limits(robot, q):
            stats.rejected["joint position limit"] += 1
            continue
        try:
            state = static_equilibrium(robot, q, contacts, mu, np.tile(normal, (len(contacts), 1)))
        except EquilibriumInfeasible:
            stats.rejected["no equilibrium forces"] += 1
            continue
        if np.any(np.abs(state.tau) > robot.tau_max):
            stats.rejected["torque limit"] += 1
            continue
        out.append(SampledStance(state, float(np.rad2deg(slope)), float(heading)))
        stats.kept += 1
    return out, stats


def nominal_on_slope(robot: Robot, slope_deg: float, heading: float = 0.0) -> np.ndarray:
    """The nominal stance rotated onto a plane of the given slope, legs re-solved by IK.

    The plane passes through the nominal feet; the base keeps its pose relative to it.
    Raises ``ValueError`` if the legs cannot reach (the slope is too steep for the stance).
    """
    q0 = robot.q_nominal
    if not robot.spec.floating_base or slope_deg == 0.0:
        return q0.copy()
    data = robot.model.createData()
    frame = ground_rotation(np.deg2rad(slope_deg), heading)
    feet = robot.spec.contact_frames
    nominal_feet = frame_positions(robot, data, q0, feet)
    nominal_feet[:, 2] = 0.0
    q = q0.copy()
    base = pin.XYZQUATToSE3(q0[:7])
    q[:7] = pin.SE3ToXYZQUAT(pin.SE3(frame @ base.rotation, frame @ base.translation))
    q, err = _leg_ik(robot, data, q, feet, nominal_feet @ frame.T)
    if err > 1e-6 or not _within_position_limits(robot, q):
        raise InvalidConfig(f"the legs cannot stand on a {slope_deg}° slope (IK error {err:.2g} m)")
    return q
