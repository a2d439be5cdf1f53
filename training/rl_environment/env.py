"""``suf/RobustStance-v1``: a thin gymnasium shell around :mod:`training.rl_environment.stance`.

Observation (float32): base offset (6), joint positions (n_j), gripper target minus its
nominal position (3), slope [rad], μ: only what a robot knows. Action: base offset change in
[−1, 1]⁶ scaled by the step sizes, then ``arm_null_space`` (3) arm motions along the null space
of the gripper's position (the gripper stays on target; IK re-solves the rest). Reward:
:func:`~training.rl_environment.stance.reward`, the change of ρ_best (DESIGN §3.5), the SUF the
configuration allows with its best contact forces, which the policy cannot choose but the
controller can: exact by default, ``reward='best-surrogate'`` for the shipped ρ_best network.
Episodes end by truncation after ``episode_steps``; ``info['exact_suf']`` on the last step is
the exact ρ_best the episode is judged by, whatever the reward. All randomness comes from
``self.np_random`` (seeded by ``reset(seed=...)``).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import gymnasium as gym
import numpy as np

from surrogate.errors import InvalidConfig
from surrogate.network.arrays import StackedEnsemble
from training.rl_environment.ik import CompiledIK
from training.rl_environment.stance import (
    StanceEnvParams,
    StanceOutcome,
    action_step,
    clip_offset,
    exact_final,
    move,
    resolve_checkpoint,
    reward,
    sample_episode,
)
from trajopt.measures import get_target
from trajopt.model.robots import load_robot
from trajopt.suf.best_forces import BestForceSolver
from trajopt.transcription.surrogate_binding import load_surrogate

ENV_ID = "suf/RobustStance-v1"
"""The gymnasium id of :class:`RobustStanceEnv` (registered by importing :mod:`training.rl_environment`)."""


def robot_and_surrogate(params: StanceEnvParams):
    """The environment's robot and network (None for ``reward='best'``), checked against each other.

    Cheap (no solver is built): ``suf rl train`` calls it before it starts worker processes,
    so that a checkpoint of another robot or target is one error line, not a worker's traceback.
    """
    robot = load_robot(params.robot)
    if not robot.spec.floating_base:
        raise InvalidConfig(f"RobustStance needs a legged robot; {robot.name} has a fixed base")
    if params.reward == "best":
        return robot, None
    surrogate = load_surrogate(robot, resolve_checkpoint(params.checkpoint))
    if not get_target(surrogate.target).of_configuration:
        raise InvalidConfig(f"reward {params.reward!r} needs a checkpoint of target 'best'; "
                            f"{params.checkpoint} has target {surrogate.target!r}")  # fmt: skip
    return robot, surrogate


def observation_box(params: StanceEnvParams, robot) -> gym.spaces.Box:
    """Finite bounds of every observation entry, from the params and the joint limits."""
    limit = np.asarray(params.pose_limit, float)
    lo_q, hi_q = robot.model.lowerPositionLimit[7:], robot.model.upperPositionLimit[7:]
    target = np.full(3, params.target_range)
    low = np.r_[-limit, lo_q, -target, 0.0, params.mu_range[0]]
    high = np.r_[limit, hi_q, target, np.deg2rad(params.max_slope_deg), params.mu_range[1]]
    return gym.spaces.Box(low.astype(np.float32), high.astype(np.float32), dtype=np.float32)


class RobustStanceEnv(gym.Env):
    """Move the base and arm of a standing quadruped-with-arm to make it robust (see the module docstring)."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(self, params: StanceEnvParams | None = None, render_mode: str | None = None, **overrides):
        self.params = dataclasses.replace(params or StanceEnvParams(), **overrides)
        if render_mode not in (None, "rgb_array"):
            raise InvalidConfig(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.render_mode = render_mode
        self.robot, self.surrogate = robot_and_surrogate(self.params)
        self.ik = CompiledIK(self.robot)
        self.best_solver = BestForceSolver(self.robot)
        self.stacked = StackedEnsemble.of(self.surrogate.members) if self.surrogate else None
        self.observation_space = observation_box(self.params, self.robot)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (6 + self.params.arm_null_space,), np.float32)
        self.episode = None
        self.now: StanceOutcome | None = None
        self.steps = 0
        self.history: list[np.ndarray] = []

    def _obs(self) -> np.ndarray:
        e, now = self.episode, self.now
        extra = [np.deg2rad(e.slope_deg), e.mu]
        obs = np.concatenate([now.offset, now.q[7:], e.target_offset, extra]).astype(np.float32)
        return np.clip(obs, self.observation_space.low, self.observation_space.high)

    def _info(self, final: bool) -> dict:
        info = {"ik_residual": self.now.ik_residual, "violations": len(self.now.violations),
                "slope_deg": self.episode.slope_deg}  # fmt: skip
        if self.surrogate is not None:  # best-surrogate: the network's prediction
            info["suf_pred"] = self.now.suf_pred
        if final:
            info["exact_suf"] = exact_final(self.robot, self.now, self.episode, self.params, self.best_solver)
        return info

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Draw an episode; the robot starts at the nominal base pose with the gripper on target."""
        super().reset(seed=seed)
        self.best_solver.reset()  # an episode's ρ_best values depend on its own steps only
        self.episode = sample_episode(self.params, self.robot, self.np_random)
        e = self.episode
        self.now = move(self.robot, self.ik, e, np.zeros(6), e.q_nominal, self.params, self.surrogate,
                        self.stacked, self.best_solver)  # fmt: skip
        self.steps = 0
        self.history = [self.now.q.copy()]
        return self._obs(), self._info(final=False)

    def step(self, action):
        """Move the base and the arm by the scaled action, re-solve IK, reward the change of ρ_best."""
        if self.now is None:
            raise RuntimeError("call reset() before step()")
        action = np.asarray(action, float)
        offset = clip_offset(self.now.offset + action_step(action[:6], self.params), self.params)
        prev = self.now
        start = prev.q
        if self.params.arm_null_space:  # the arm moves in the null space of its EE position
            basis = self.ik.arm_null_space(prev.q, self.params.arm_null_space, prev.arm_jacobian)
            start = prev.q.copy()
            start[self.ik.arm_columns] += basis @ (np.clip(action[6:], -1.0, 1.0) * self.params.step_arm)
        self.now = move(self.robot, self.ik, self.episode, offset, start, self.params, self.surrogate,
                        self.stacked, self.best_solver)  # fmt: skip
        self.steps += 1
        self.history.append(self.now.q.copy())
        truncated = self.steps >= self.params.episode_steps
        return (
            self._obs(),
            float(reward(prev, self.now, self.params)),
            False,
            truncated,
            self._info(truncated),
        )

    def render(self):
        """An RGB image of the stick figure at the current configuration (``render_mode='rgb_array'``)."""
        if self.render_mode != "rgb_array" or self.now is None:
            return None
        from training.rl_environment.render import stick_figure_rgb

        return stick_figure_rgb(self.robot, self.now.q, self.episode.target)

    def export_html(self, path: str | Path) -> Path:
        """The configurations of the episode so far as a self-contained meshcat HTML animation."""
        from trajopt.reports.viewer import write_animation_html

        Q = np.array(self.history)
        suf = np.full(len(Q), np.nan)
        return write_animation_html(self.robot, Q, suf, 1.0 / self.metadata["render_fps"], Path(path))
