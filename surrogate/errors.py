"""Every exception the package raises on purpose, under one base :class:`SufError`.

It lives in the lowest layer (``surrogate``) so that every layer can raise from it. The
CLI catches :class:`SufError` alone and prints one ``error:`` line. Each message says
what went wrong and, where there is one, the valid choices or the fix.
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path


class SufError(Exception):
    """Base class of every error this package raises on purpose."""


def _choices(valid: Iterable[str]) -> str:
    return ", ".join(sorted(valid)) or "(none)"


class _PlainKeyError(KeyError):
    """A ``KeyError`` whose message is not quoted when printed."""

    def __str__(self) -> str:
        return self.args[0]


# -- robot models and states (trajopt.model) ---------------------------------------------
class UnknownRobot(SufError, _PlainKeyError):
    """A robot name that is neither registered nor a path to a spec TOML file."""

    def __init__(self, name: str, known: Iterable[str]):
        self.name, self.known = name, tuple(sorted(known))
        super().__init__(
            f"unknown robot {name!r}; registered robots: {_choices(self.known)}, "
            "or pass a path to a robot spec .toml file"
        )


class FrameNotFound(SufError, _PlainKeyError):
    """A frame name the robot model does not have."""

    def __init__(self, name: str, valid: Iterable[str], role: str = "frame"):
        self.name, self.valid = name, tuple(sorted(valid))
        super().__init__(f"{role} {name!r} not in the model; valid choices: {_choices(self.valid)}")


class InvalidRobotSpec(SufError, ValueError):
    """A robot spec (registered or TOML) that cannot describe a robot."""


class InvalidState(SufError, ValueError):
    """A state with the wrong shape or non-finite entries."""


class EquilibriumInfeasible(SufError):
    """No contact forces inside the friction pyramids balance gravity at this configuration."""


class SolverFailed(SufError):
    """A numerical solver ended without a solution; the message holds its status."""


# -- tasks and planning (trajopt.transcription) -------------------------------------------
class UnknownTask(SufError, _PlainKeyError):
    """A task name that is not registered."""

    def __init__(self, name: str, known: Iterable[str]):
        super().__init__(f"unknown task {name!r}; tasks: {_choices(known)}")


class InvalidTask(SufError, ValueError):
    """A task or objective that does not fit the robot (unknown foot, objective, or option)."""


class PlanFailed(SufError):
    """IPOPT ended without a feasible trajectory; ``result`` holds the solve and its worst constraints."""

    def __init__(self, result):
        self.result = result
        worst = ", ".join(f"{name} ({value:.3g})" for name, value in result.worst_constraints[:3])
        super().__init__(
            f"{result.objective} on {result.task} ended with {result.status} after {result.iterations} "
            f"iterations; most violated: {worst or 'none'}"
        )


class BadTrajectory(SufError):
    """A trajectory file that cannot be read; the message says why."""


# -- datasets (datagen) ------------------------------------------------------------------
class CorruptDataset(SufError, ValueError):
    """A dataset folder whose manifest or shards cannot be trusted; the message says which file."""


class UnlabelledDataset(CorruptDataset):
    """Datasets without the labels a command needs (for example both the affine SUF and ρ*)."""


# -- checkpoints (surrogate.checkpoint) ---------------------------------------------------
class CheckpointError(SufError, ValueError):
    """A checkpoint that cannot be read (missing, corrupt, or of another format)."""


class CheckpointMismatch(CheckpointError):
    """A checkpoint made for another robot, URDF or feature spec; the message lists what differs."""

    def __init__(self, path: Path, differences: list[str]):
        self.differences = differences
        super().__init__(f"checkpoint {path} does not match: " + "; ".join(differences))


# -- configuration and environment ------------------------------------------------------
class InvalidConfig(SufError, ValueError):
    """A configuration value or argument outside its documented range; the message names it."""


class UnsupportedModel(SufError, NotImplementedError):
    """A robot model with a joint type or structure the symbolic dynamics do not support."""


class SamplingFailed(SufError, RuntimeError):
    """A random sampler ran out of draws before it found enough valid samples."""


class MissingDependency(SufError, RuntimeError):
    """An optional package a command needs is not installed; the message says what to install."""


def require(condition: bool, message: str) -> None:
    """Raise :class:`InvalidConfig` with ``message`` unless ``condition`` holds (for ``__post_init__``)."""
    if not condition:
        raise InvalidConfig(message)
