"""Benchmark tasks of DESIGN §5 as small declarative definitions.

A :class:`Task` says what the EE must do (targets at fractions of the motion, an optional
path), which feet swing when, and the terrain. The transcription reads it; a new task is a
new :class:`Task` value, with no change to the transcription.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from types import MappingProxyType

import numpy as np

from surrogate.errors import InvalidConfig, UnknownTask
from trajopt.model.friction import slope_normal
from trajopt.model.robots import Robot

FOOT_QUADRANTS = MappingProxyType(
    {"LF_FOOT": (1, 1), "RF_FOOT": (1, -1), "LH_FOOT": (-1, 1), "RH_FOOT": (-1, -1)}
)
"""Signs of (x forward, y left) in the base frame of each foot the tasks name (ANYmal's)."""


def _base_frame_positions(robot: Robot) -> dict[str, np.ndarray]:
    """Each contact frame's position in the base frame at the nominal pose."""
    import pinocchio as pin

    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, robot.q_nominal)
    base = data.oMi[1] if robot.spec.floating_base else pin.SE3.Identity()
    return {f: base.actInv(data.oMf[robot.frame_id(f)]).translation for f in robot.spec.contact_frames}


@dataclass(frozen=True)
class EETarget:
    """The EE at ``offset`` from its initial position at a fraction of the motion."""

    at: float
    """Fraction of the motion in [0, 1]; rounded to the nearest knot."""
    offset: tuple[float, float, float]
    """World-frame offset [m] from the initial EE position."""
    hold_orientation: bool = False
    """Also keep the initial EE orientation at that knot."""


@dataclass(frozen=True)
class Task:
    """One benchmark task (DESIGN §5)."""

    name: str
    robot: str
    duration: float
    """Seconds."""
    knots: int
    targets: tuple[EETarget, ...] = ()
    circle_radius: float = 0.0
    """If > 0: the EE follows one turn of a vertical circle (y–z plane) of this radius,
    starting and ending at its initial position (hand wheel)."""
    plane: bool = False
    """Keep the EE at its initial height at every knot (a line on a plane)."""
    hold_ee: bool = False
    """Keep the EE at its initial position at every knot (gripper still)."""
    swing: tuple[tuple[str, float], ...] = ()
    """``(foot, lift-off fraction)``: the foot leaves the ground then and stays off."""
    swing_clearance: float = 0.05
    """Height [m] a swinging foot reaches above the ground at the last knot."""
    slope_deg: float = 0.0
    free_footholds: float = 0.0
    """If > 0: stance feet xy are variables within ± this many metres (footstep)."""
    mu: float | None = None
    """Friction coefficient; the robot's by default."""
    description: str = ""

    def __post_init__(self) -> None:
        if self.knots < 3 or self.duration <= 0:
            raise InvalidConfig(f"task {self.name}: needs knots >= 3 and duration > 0")
        for t in self.targets:
            if not 0 <= t.at <= 1:
                raise InvalidConfig(f"task {self.name}: target fractions must be in [0, 1]")

    @property
    def step(self) -> float:
        """Time step ``h = T / (M − 1)``."""
        return self.duration / (self.knots - 1)

    def knot(self, fraction: float) -> int:
        """Knot index of a fraction of the motion."""
        return int(round(fraction * (self.knots - 1)))

    def stance(self, robot: Robot, k: int) -> tuple[str, ...]:
        """Feet in contact at knot ``k`` (for its forces ``λ_k``)."""
        lifted = {foot for foot, at in self.swing if k >= self.knot(at)}
        return tuple(f for f in robot.spec.contact_frames if f not in lifted)

    def for_robot(self, robot: Robot) -> Task:
        """The task with its swing feet named by ``robot``'s contact frames.

        A foot the robot has keeps its name; another is the robot's contact frame in the same
        quadrant of the base frame (front/hind, left/right; :data:`FOOT_QUADRANTS`) at the
        nominal pose, so a quadrant task runs on any quadruped. ``InvalidTask`` if none fits.
        """
        if all(foot in robot.spec.contact_frames for foot, _ in self.swing):
            return self
        from surrogate.errors import InvalidTask

        positions = _base_frame_positions(robot)
        swing = []
        for foot, at in self.swing:
            if foot in robot.spec.contact_frames:
                swing.append((foot, at))
                continue
            signs = FOOT_QUADRANTS.get(foot)
            same = [f for f, p in positions.items() if signs and np.sign(p[0]) == signs[0]
                    and np.sign(p[1]) == signs[1]]  # fmt: skip
            if len(same) != 1:
                raise InvalidTask(
                    f"task {self.name} swings {foot!r}, and {robot.name} has {len(same)} contact frames "
                    f"in its quadrant: {robot.spec.contact_frames}"
                )
            swing.append((same[0], at))
        return replace(self, swing=tuple(swing))

    def normal(self) -> np.ndarray:
        """Ground normal of every foot."""
        return slope_normal(np.deg2rad(self.slope_deg))

    def ee_positions(self, p0: np.ndarray) -> dict[int, np.ndarray]:
        """Required EE positions by knot, from the initial EE position ``p0``."""
        out: dict[int, np.ndarray] = {}
        M = self.knots
        if self.hold_ee:
            out.update({k: p0.copy() for k in range(1, M - 1)})
        if self.circle_radius > 0:  # the turn ends at knot M−1 (v_M = 0 repeats it)
            r = self.circle_radius
            centre = p0 - np.array([0.0, r, 0.0])
            for k in range(1, M - 1):
                angle = 2 * np.pi * k / (M - 2)
                out[k] = centre + r * np.array([0.0, np.cos(angle), np.sin(angle)])
        for t in self.targets:
            out[self.knot(t.at)] = p0 + np.array(t.offset)
        return out

    def with_options(self, **changes) -> Task:
        """A copy with some fields changed (knots, duration, slope_deg, ...)."""
        return replace(self, **changes)


TASKS = MappingProxyType(
    {
        t.name: t
        for t in (
            Task(
                "arm-line",
                "panda",
                1.0,
                11,
                targets=(EETarget(1.0, (0.0, 0.3, 0.0), hold_orientation=True),),
                plane=True,
                description="EE moves 30 cm along y on its initial horizontal plane (thesis 3.6-3.7)",
            ),
            Task(
                "pick-place",
                "anymal_kinova",
                1.0,
                11,
                targets=(EETarget(1.0, (0.0, 0.15, 0.0), hold_orientation=True),),
                description="feet fixed, flat ground, gripper moved 15 cm sideways (thesis 4.7)",
            ),
            Task(
                "pick-place-ramp",
                "anymal_kinova",
                1.0,
                11,
                slope_deg=10.0,
                targets=(EETarget(1.0, (0.0, 0.15, 0.0), hold_orientation=True),),
                description="pick-place standing on a ramp, contact normals tilted (thesis 4.7)",
            ),
            Task(
                "hand-wheel",
                "anymal_kinova",
                2.0,
                11,
                circle_radius=0.1,
                description="EE follows one turn of a vertical circle of radius 10 cm (thesis 5.4.3)",
            ),
            Task(
                "leg-lift",
                "anymal_kinova",
                1.5,
                11,
                hold_ee=True,
                swing=(("LH_FOOT", 0.5),),
                description="left hind foot leaves the ground mid-motion, gripper still (thesis 5.4.5)",
            ),
            Task(
                "footstep",
                "anymal_kinova",
                1.0,
                11,
                free_footholds=0.1,
                targets=(EETarget(1.0, (0.15, 0.0, -0.1)),),
                description="feet xy are variables (±10 cm), EE reaches a target (thesis 5.5)",
            ),
        )
    }  # fmt: skip
)


def get_task(name: str) -> Task:
    """A registered task by name; :class:`UnknownTask` lists the names."""
    if name not in TASKS:
        raise UnknownTask(name, TASKS)
    return TASKS[name]


__all__ = ["EETarget", "TASKS", "Task", "get_task"]
