"""How the benchmarks read the options :mod:`bench.registry` declares: checkpoints, ROBOT=PATH, progress."""

from __future__ import annotations

from pathlib import Path

from surrogate.errors import InvalidConfig
from trajopt.model.robots import load_robot


def robot_checkpoint(robot, checkpoint: str | None, none_ok: bool = False) -> str:
    """``--checkpoint``, else the robot's own ``checkpoints/NAME`` (never another robot's)."""
    if checkpoint:
        return checkpoint
    default = Path("checkpoints") / robot.name
    if not (default / "manifest.json").is_file():
        raise InvalidConfig(f"no checkpoint of {robot.name} at {default}: pass --checkpoint PATH"
                            + (" (or --checkpoint none)" if none_ok else ""))  # fmt: skip
    return str(default)


def keyed_paths(specs: list[str] | None, robots: list[str], option: str) -> dict[str, str]:
    """``ROBOT=PATH`` options by robot key; ROBOT is the --robot text or the robot's name.

    A bare PATH is the only robot's; a key that names no robot of the run is refused.
    """
    if not specs:
        return {}
    names = {load_robot(r).name: r for r in robots}
    keyed = {}
    for spec in specs:
        key, sep, path = spec.partition("=")
        if not sep:
            if len(robots) != 1:
                raise InvalidConfig(f"{option} {spec}: give ROBOT=PATH when comparing several robots "
                                    f"({', '.join(robots)})")  # fmt: skip
            key, path = robots[0], spec
        robot = key if key in robots else names.get(key)
        if robot is None or not path:
            raise InvalidConfig(f"{option} {spec}: ROBOT must be one of the compared robots "
                                f"({', '.join(sorted({*robots, *names}))}) and PATH not empty")  # fmt: skip
        keyed[robot] = path
    return keyed


def say(text: str) -> None:
    """One progress line of a benchmark that runs solve after solve (``… TEXT``), shown at once."""
    print(f"… {text}", flush=True)
