"""The robust-stance problem as pure functions: episodes, base moves, IK, equilibrium, reward.

The quadruped with an arm stands with its feet fixed on flat or sloped ground; its gripper
holds a target drawn per episode. An action moves the base pose by a bounded step and the
arm along its gripper's null space; compiled damped least-squares IK
(:mod:`training.rl_environment.ik`) re-solves the joints so that the feet stay put and the gripper stays
on target. The robustness is the best-force SUF ρ_best of the configuration (DESIGN §3.5),
exact (one SOCP) or predicted from the configuration alone by a ``best``-target surrogate.
:class:`training.rl_environment.env.RobustStanceEnv` is a thin gymnasium shell.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from surrogate.cost import SurrogateCost
from surrogate.errors import InvalidConfig
from surrogate.network.arrays import StackedEnsemble
from training.rl_environment.ik import CompiledIK
from trajopt.model.friction import slope_normal
from trajopt.model.kinematics import frame_positions
from trajopt.model.robots import Robot
from trajopt.model.stances import nominal_on_slope
from trajopt.model.state import StanceState
from trajopt.suf.best_forces import BestForceSolver

REWARDS = ("best", "best-surrogate")
"""The best-force SUF ρ_best of the configuration (DESIGN §3.5), exact (``best``) or predicted
(``best-surrogate``, the network of :attr:`StanceEnvParams.checkpoint`)."""
ROOT = Path(__file__).resolve().parents[2]
"""The project folder: a relative checkpoint path not found from the working directory is looked up here."""


def resolve_checkpoint(path: str) -> Path:
    """``path`` as given if it exists (or is absolute), else relative to the project folder."""
    given = Path(path)
    return given if given.is_absolute() or given.exists() else ROOT / given


@dataclass(frozen=True)
class StanceEnvParams:
    """Everything that defines the environment (saved with a trained policy)."""

    robot: str = "anymal_kinova"
    checkpoint: str = "checkpoints/anymal_kinova-best"
    """The ρ_best surrogate (``suf learn --target best``) of ``reward='best-surrogate'``; not loaded
    for ``reward='best'``."""
    reward: str = "best"
    episode_steps: int = 25
    step_translation: float = 0.01
    """[m] Largest base translation per step along each axis."""
    step_rotation: float = 0.03
    """[rad] Largest base roll / pitch / yaw change per step."""
    pose_limit: tuple[float, ...] = (0.12, 0.12, 0.10, 0.3, 0.3, 0.4)
    """Bounds of the base offset (x, y, z [m], roll, pitch, yaw [rad]) from the nominal pose."""
    target_range: float = 0.06
    """[m] Half-range of the gripper target around the nominal gripper position, per axis."""
    sloped_fraction: float = 0.5
    max_slope_deg: float = 15.0
    mu_range: tuple[float, float] = (0.5, 1.0)
    ik_calls: int = 8
    """Most compiled IK calls per move (each 3 DLS iterations, :mod:`training.rl_environment.ik`)."""
    suf_scale: float = 10.0
    """[N] SUF per unit of reward."""
    ik_penalty: float = 100.0
    """Reward lost per metre of IK residual (feet and gripper), at most ``limit_penalty`` a step."""
    limit_penalty: float = 1.0
    """Reward lost on a step whose configuration no forces within the limits hold."""
    arm_null_space: int = 3
    """Action entries that move the arm in the null space of its EE position (0: the base alone)."""
    step_arm: float = 0.05
    """[rad] Largest arm motion per step along each null-space direction."""

    def __post_init__(self) -> None:
        if self.reward not in REWARDS:
            raise InvalidConfig(f"reward must be one of {REWARDS}, got {self.reward!r}")
        if self.episode_steps < 1 or len(self.pose_limit) != 6:
            raise InvalidConfig("episode_steps must be >= 1 and pose_limit has 6 entries")
        if self.ik_calls < 1:
            raise InvalidConfig(f"ik_calls must be >= 1, got {self.ik_calls}")
        if not 0 <= self.arm_null_space <= 3 or self.step_arm < 0:
            raise InvalidConfig("arm_null_space must be in 0…3 (a 6-joint arm holding its EE position) "
                                "and step_arm >= 0")  # fmt: skip


@dataclass(frozen=True)
class Episode:
    """What is drawn at reset: the ground, friction, the gripper target, the nominal pose."""

    slope_deg: float
    mu: float
    normal: np.ndarray
    q_nominal: np.ndarray
    feet: np.ndarray
    """(n_c, 3) fixed foot positions."""
    target: np.ndarray
    """(3,) gripper target [m], world frame."""
    target_offset: np.ndarray
    """(3,) target minus the nominal gripper position."""


@dataclass(frozen=True)
class StanceOutcome:
    """The robot after one move: configuration, IK residual, the state of ρ_best's forces, SUF."""

    offset: np.ndarray
    q: np.ndarray
    ik_residual: float
    state: StanceState | None
    """The state with ρ_best's optimal forces (``reward='best'``); None when not solved."""
    violations: tuple[str, ...]
    suf: float
    """ρ_best used by the reward (predicted or exact); 0 for an invalid state."""
    suf_pred: float
    """The network's ρ̂_best (NaN for the exact reward)."""
    arm_jacobian: np.ndarray | None = None
    """(3, n_arm) gripper Jacobian on its limb at ``q`` (from the IK call), for the next null space."""

    @property
    def valid(self) -> bool:
        """True when ρ_best was solved (forces within the limits hold the pose) or predicted."""
        return not self.violations


def sample_episode(params: StanceEnvParams, robot: Robot, rng: np.random.Generator) -> Episode:
    """Draw slope, μ and target; the nominal stance is rotated onto the slope (feet on it)."""
    slope = float(rng.uniform(0, params.max_slope_deg)) if rng.random() < params.sloped_fraction else 0.0
    mu = float(rng.uniform(*params.mu_range))
    q0 = nominal_on_slope(robot, slope)
    data = robot.model.createData()
    feet = frame_positions(robot, data, q0, robot.spec.contact_frames)
    ee0 = frame_positions(robot, data, q0, (robot.spec.ee_frame,))[0]
    offset = rng.uniform(-params.target_range, params.target_range, 3)
    return Episode(slope, mu, slope_normal(np.deg2rad(slope)), q0, feet, ee0 + offset, offset)


def _rpy(roll: float, pitch: float, yaw: float) -> np.ndarray:
    return pin.rpy.rpyToMatrix(roll, pitch, yaw)


def base_configuration(episode: Episode, offset: np.ndarray, q_joints_from: np.ndarray) -> np.ndarray:
    """``q`` with the base at the nominal pose moved by ``offset`` (world translation, local rpy)."""
    nominal = pin.XYZQUATToSE3(episode.q_nominal[:7])
    base = pin.SE3(nominal.rotation @ _rpy(*offset[3:]), nominal.translation + offset[:3])
    q = q_joints_from.copy()
    q[:7] = pin.SE3ToXYZQUAT(base)
    return q


def ik_targets(episode: Episode) -> np.ndarray:
    """The stacked foot and gripper targets of :class:`~training.rl_environment.ik.CompiledIK`."""
    return np.concatenate([episode.feet.ravel(), episode.target])


def best_suf(robot: Robot, q: np.ndarray, episode: Episode, solver: BestForceSolver | None = None):
    """Exact best-force SUF of ``q`` on the episode's ground (DESIGN §3.5): a :class:`BestForceResult`.

    ``solver``: a kept :class:`BestForceSolver` for the robot's contact frames (set up once).
    """
    solver = solver or BestForceSolver(robot)
    return solver.solve(q, episode.mu, np.tile(episode.normal, (len(robot.spec.contact_frames), 1)))


def predicted_best(surrogate: SurrogateCost, robot: Robot, q: np.ndarray, episode: Episode,
                   stacked: StackedEnsemble | None = None) -> float:  # fmt: skip
    """A ``best``-target surrogate's ρ̂_best of ``q`` (configuration features: no τ or λ needed).

    ``stacked``: the surrogate's members as one :class:`StackedEnsemble` (the same value, faster).
    """
    n = len(robot.spec.contact_frames)
    normals = np.tile(episode.normal, (n, 1))
    X = surrogate.features(q, np.zeros(robot.nj), np.zeros(3 * n), np.ones(n), normals, episode.mu)
    return stacked.mean(X) if stacked is not None else float(surrogate.predict(X[None])[0])


def move(
    robot: Robot,
    ik: CompiledIK,
    episode: Episode,
    offset: np.ndarray,
    q_prev: np.ndarray,
    params: StanceEnvParams,
    surrogate: SurrogateCost | None,
    stacked: StackedEnsemble | None = None,
    best_solver: BestForceSolver | None = None,
) -> StanceOutcome:
    """The robot at base ``offset``: IK warm-started at ``q_prev``, then ρ_best of the reward kind.

    ``best`` solves ρ_best's SOCP (its state carries the optimal forces); ``best-surrogate``
    only evaluates the network.
    """
    start = base_configuration(episode, offset, q_prev)
    solved = ik.solve(start, ik_targets(episode), max_calls=params.ik_calls)
    q, J = solved.q, solved.arm_jacobian
    if params.reward == "best-surrogate":
        pred = predicted_best(surrogate, robot, q, episode, stacked)
        return StanceOutcome(offset, q, solved.residual, None, (), pred, pred, J)
    result = best_suf(robot, q, episode, best_solver)
    violations = () if result.ok else (f"no forces hold the pose within the limits ({result.status})",)
    rho = float(result.rho) if result.ok else 0.0
    return StanceOutcome(offset, q, solved.residual, result.state, violations, rho, float("nan"), J)


def exact_final(robot: Robot, outcome: StanceOutcome, episode: Episode, params: StanceEnvParams,
                best_solver: BestForceSolver | None = None) -> float:  # fmt: skip
    """The exact ρ_best (§3.5) an episode is judged by; 0 if no forces hold the pose."""
    if params.reward == "best":
        return outcome.suf
    result = best_suf(robot, outcome.q, episode, best_solver)
    return float(result.rho) if result.ok else 0.0


def reward(prev: StanceOutcome, now: StanceOutcome, params: StanceEnvParams) -> float:
    """Change of SUF (in ``suf_scale`` units) minus the IK-residual and limit penalties."""
    ik = min(params.ik_penalty * now.ik_residual, params.limit_penalty)
    penalty = ik + (params.limit_penalty if now.violations else 0.0)
    return (now.suf - prev.suf) / params.suf_scale - penalty


def clip_offset(offset: np.ndarray, params: StanceEnvParams) -> np.ndarray:
    """The offset within :attr:`StanceEnvParams.pose_limit`."""
    limit = np.asarray(params.pose_limit)
    return np.clip(offset, -limit, limit)


def action_step(action: np.ndarray, params: StanceEnvParams) -> np.ndarray:
    """Offset change of an action in [−1, 1]⁶."""
    a = np.clip(np.asarray(action, float), -1.0, 1.0)
    t, r = params.step_translation, params.step_rotation
    return a * np.array([t, t, t, r, r, r])
