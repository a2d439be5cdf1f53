"""``suf robots``: the registered robots with DoF, contacts, EE, mass and torque limits."""

from __future__ import annotations

import argparse

from training.cli.common import ROBOT_HELP
from trajopt.model.robots import REGISTERED, load_robot
from trajopt.reports.tables import markdown_table


def cmd_robots(args: argparse.Namespace) -> int:
    """List robots with DoF, contacts, EE, mass and torque limits."""
    rows = []
    for name in args.robot or list(REGISTERED):
        robot = load_robot(name)
        limits = robot.tau_max
        rows.append((robot.name, "floating" if robot.spec.floating_base else "fixed", robot.nj,
                     " ".join(robot.spec.contact_frames) or "-", robot.spec.ee_frame, robot.total_mass,
                     f"{limits.min():g}–{limits.max():g}", robot.spec.friction))  # fmt: skip
    header = (
        "robot",
        "base",
        "actuated DoF",
        "contacts",
        "EE frame",
        "mass [kg]",
        "torque limits [N·m]",
        "mu",
    )
    print(markdown_table(header, rows))
    return 0


def register(sub, bench_sub) -> None:
    """Add ``suf robots``."""
    p = sub.add_parser("robots", help="list registered robots")
    p.add_argument("--robot", action="append", help=ROBOT_HELP + " (repeatable)")
    p.set_defaults(func=cmd_robots)
