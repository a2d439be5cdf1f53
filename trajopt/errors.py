"""Exceptions of the package. Each says what went wrong and lists the valid choices."""

from __future__ import annotations

from collections.abc import Iterable


class SufError(Exception):
    """Base class of every error this package raises on purpose."""


def _choices(valid: Iterable[str]) -> str:
    return ", ".join(sorted(valid)) or "(none)"


class UnknownRobot(SufError, KeyError):
    """A robot name that is neither registered nor a path to a spec TOML file."""

    def __init__(self, name: str, known: Iterable[str]):
        self.name, self.known = name, tuple(sorted(known))
        super().__init__(
            f"unknown robot {name!r}; registered robots: {_choices(self.known)}, "
            "or pass a path to a robot spec .toml file"
        )

    def __str__(self) -> str:  # KeyError would quote the message
        return self.args[0]


class FrameNotFound(SufError, KeyError):
    """A frame name the robot model does not have."""

    def __init__(self, name: str, valid: Iterable[str], role: str = "frame"):
        self.name, self.valid = name, tuple(sorted(valid))
        super().__init__(f"{role} {name!r} not in the model; valid choices: {_choices(self.valid)}")

    def __str__(self) -> str:
        return self.args[0]


class InvalidRobotSpec(SufError, ValueError):
    """A robot spec (registered or TOML) that cannot describe a robot."""


class InvalidState(SufError, ValueError):
    """A state with the wrong shape or non-finite entries."""


class EquilibriumInfeasible(SufError):
    """No contact forces inside the friction pyramids balance gravity at this configuration."""


class SolverFailed(SufError):
    """A numerical solver ended without a solution; the message holds its status."""
