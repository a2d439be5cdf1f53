"""What several command groups share: robot and task help strings, and Markdown tables."""

from __future__ import annotations

from trajopt.model.robots import DEFAULT_ROBOT, REGISTERED

ROBOT_HELP = f"registered name ({', '.join(REGISTERED)}) or path to a robot spec .toml"

__all__ = ["DEFAULT_ROBOT", "ROBOT_HELP"]
