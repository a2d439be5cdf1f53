"""Random instances of the benchmark tasks (DESIGN §5) for datasets and held-out comparisons.

An instance is a registered :class:`~trajopt.transcription.tasks.Task` with its EE targets, circle
radius, slope, friction, lift-off time and knot count drawn around the registered values.
It is a pure function of its random generator, so ``(seed, index)`` names it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from surrogate.errors import InvalidConfig
from trajopt.model.robots import Robot
from trajopt.transcription.tasks import TASKS, EETarget, Task

COMPARE_STREAM = 7_000_001
"""First entropy word of held-out (comparison) instances; datasets use their own seed words."""


@dataclass(frozen=True)
class InstanceSamplerConfig:
    """Ranges of the task-instance sampler."""

    tasks: tuple[str, ...] = ()
    """Tasks to draw from; empty means every registered task written for the robot, except footstep."""
    target_noise: float = 0.06
    """Half-range [m] added to each coordinate of every EE target offset."""
    radius: tuple[float, float] = (0.06, 0.12)
    """Range of the hand-wheel radius [m]."""
    max_slope_deg: float = 20.0
    """Largest slope of ramp tasks; other tasks stay on flat ground."""
    mu: tuple[float, float] = (0.5, 1.0)
    lift_off: tuple[float, float] = (0.3, 0.6)
    """Range of the lift-off fraction of swing tasks."""
    knots: tuple[int, ...] = (11, 21)
    """Knot counts to draw from."""

    def task_names(self, robot: Robot) -> tuple[str, ...]:
        """The tasks this config draws from for ``robot``."""
        if self.tasks:
            unknown = [t for t in self.tasks if t not in TASKS]
            if unknown:
                raise InvalidConfig(f"unknown tasks {unknown}; registered: {', '.join(TASKS)}")
            return self.tasks
        base = "floating" if robot.spec.floating_base else "fixed"
        own = [t for t in TASKS.values() if _base_of(t) == base and t.name != "footstep"]
        return tuple(t.name for t in own)


def _base_of(task: Task) -> str:
    return "fixed" if task.robot == "panda" else "floating"


def sample_instance(robot: Robot, rng: np.random.Generator, config: InstanceSamplerConfig) -> Task:
    """One random instance of one of the config's tasks for ``robot``."""
    names = config.task_names(robot)
    base = TASKS[names[int(rng.integers(len(names)))]]
    targets = tuple(
        EETarget(
            t.at, tuple(np.add(t.offset, rng.uniform(-1, 1, 3) * config.target_noise)), t.hold_orientation
        )
        for t in base.targets
    )
    changes: dict = {
        "targets": targets,
        "knots": int(config.knots[int(rng.integers(len(config.knots)))]),
        "mu": float(rng.uniform(*config.mu)),
    }
    if base.circle_radius > 0:
        changes["circle_radius"] = float(rng.uniform(*config.radius))
    if base.slope_deg > 0:
        changes["slope_deg"] = float(rng.uniform(0.0, config.max_slope_deg))
    if base.swing:
        changes["swing"] = tuple((foot, float(rng.uniform(*config.lift_off))) for foot, _ in base.swing)
    return base.with_options(**changes)


def instance_rng(stream: int, index: int) -> np.random.Generator:
    """The generator of instance ``index`` of a stream (a dataset seed or :data:`COMPARE_STREAM`)."""
    return np.random.default_rng([stream, index])
