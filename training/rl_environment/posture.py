"""The posture variables and the search baselines over them: random postures and an optimiser.

A posture ``p ∈ [−1, 1]⁹`` is a base offset (``p[:6]`` × the pose limits) and an arm motion
along the gripper's null space at the nominal configuration (``p[6:]`` × :data:`ARM_RANGE`);
the compiled IK then puts the feet and the gripper back. Its value is the exact ρ_best
(DESIGN §3.5), 0 when IK leaves a residual or no forces hold the pose. The baselines search
this space per episode with the exact value, which a policy never sees at run time.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize

from training.rl_environment.ik import CompiledIK
from training.rl_environment.stance import Episode, StanceEnvParams, base_configuration, best_suf, ik_targets
from trajopt.model.robots import Robot
from trajopt.suf.best_forces import BestForceSolver

ARM_RANGE = 0.6
"""[rad] Largest arm motion along each null-space direction of a posture."""
IK_TOL = 1e-6
"""[m] Largest IK residual of a posture that counts."""


@dataclass(frozen=True)
class PostureSearch:
    """The best posture a search found: its variables, exact ρ_best [N], evaluations and wall time."""

    posture: np.ndarray
    rho: float
    evaluations: int
    seconds: float


def posture_configuration(robot: Robot, ik: CompiledIK, episode: Episode, params: StanceEnvParams,
                          posture: np.ndarray) -> tuple[np.ndarray, float]:  # fmt: skip
    """``(q, IK residual)`` of a posture (variables clipped to [−1, 1])."""
    p = np.clip(np.asarray(posture, float), -1.0, 1.0)
    start = episode.q_nominal.copy()
    dims = p.size - 6
    if dims:
        start[ik.arm_columns] += ik.arm_null_space(episode.q_nominal, dims) @ (p[6:] * ARM_RANGE)
    q0 = base_configuration(episode, p[:6] * np.asarray(params.pose_limit), start)
    solved = ik.solve(q0, ik_targets(episode), max_calls=params.ik_calls)
    return solved.q, solved.residual


def posture_value(robot: Robot, ik: CompiledIK, episode: Episode, params: StanceEnvParams,
                  posture: np.ndarray, solver: BestForceSolver | None = None) -> float:  # fmt: skip
    """Exact ρ_best [N] of a posture; 0 if IK misses by more than :data:`IK_TOL` or nothing holds it."""
    q, residual = posture_configuration(robot, ik, episode, params, posture)
    if residual > IK_TOL:
        return 0.0
    result = best_suf(robot, q, episode, solver)
    return float(result.rho) if result.ok else 0.0


def random_postures(robot: Robot, ik: CompiledIK, episode: Episode, params: StanceEnvParams, samples: int,
                    rng: np.random.Generator, dims: int = 9) -> PostureSearch:  # fmt: skip
    """The best of the nominal posture and ``samples`` uniform draws."""
    start = time.perf_counter()
    solver = BestForceSolver(robot)
    best_p, best = np.zeros(dims), posture_value(robot, ik, episode, params, np.zeros(dims), solver)
    for _ in range(samples):
        p = rng.uniform(-1, 1, dims)
        value = posture_value(robot, ik, episode, params, p, solver)
        if value > best:
            best_p, best = p, value
    return PostureSearch(best_p, best, samples + 1, time.perf_counter() - start)


def optimise_posture(robot: Robot, ik: CompiledIK, episode: Episode, params: StanceEnvParams,
                     evaluations: int = 600, start: np.ndarray | None = None,
                     dims: int = 9) -> PostureSearch:  # fmt: skip
    """Powell's method (SciPy, bounded to [−1, 1]) on ``−ρ_best``, from the nominal posture (or ``start``).

    Derivative-free, as ρ_best has kinks where the binding constraints change. ``evaluations``
    bounds the exact solves.
    """
    t0 = time.perf_counter()
    seen: dict[bytes, float] = {}
    solver = BestForceSolver(robot)

    def cost(p: np.ndarray) -> float:
        key = np.round(p, 12).tobytes()
        if key not in seen:
            seen[key] = posture_value(robot, ik, episode, params, p, solver)
        return -seen[key]

    x0 = np.zeros(dims) if start is None else np.asarray(start, float)
    minimize(cost, x0, method="Powell", bounds=[(-1.0, 1.0)] * dims,
                   options={"maxfev": evaluations, "xtol": 1e-3, "ftol": 1e-4})  # fmt: skip
    key, best = max(seen.items(), key=lambda kv: kv[1])
    return PostureSearch(np.frombuffer(key).copy(), best, len(seen), time.perf_counter() - t0)
