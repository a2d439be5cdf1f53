"""``suf suf``: the affine SUF of a state (and, with ``--true``, certified bounds of ρ*)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from surrogate.errors import InvalidConfig
from training.cli.common import DEFAULT_ROBOT, ROBOT_HELP, bounded_float, finite_float, positive_float
from trajopt.defaults import DEFAULTS
from trajopt.model.friction import MU_MAX
from trajopt.model.robots import REGISTERED, load_robot
from trajopt.reports.tables import markdown_table


def _robot_name(args: argparse.Namespace) -> str:
    """``--robot``; else the robot a ``suf suf --json`` file given as ``--state`` names; else the default."""
    if args.robot is not None:
        return args.robot
    if args.state:
        try:
            raw = json.loads(Path(args.state).read_text())
        except (OSError, ValueError, RecursionError):
            return DEFAULT_ROBOT  # load_state_json says what is wrong with the file
        name = raw.get("robot") if isinstance(raw, dict) else None
        if isinstance(name, str) and name not in REGISTERED:
            raise InvalidConfig(f"--state {args.state} is of robot {name!r}, not a registered one: pass "
                                "--robot with its spec .toml")  # fmt: skip
        if isinstance(name, str):
            return name
    return DEFAULT_ROBOT


def _state_from_args(robot, args):
    from trajopt.model.equilibrium import static_equilibrium
    from trajopt.model.friction import slope_normal
    from trajopt.model.state import load_state_json, make_state

    raw = load_state_json(robot, args.state) if args.state else {"q": robot.q_nominal}
    contacts = args.contacts.split(",") if args.contacts else raw.get("contacts")
    mu = args.mu if args.mu is not None else raw.get("mu")
    normals = raw.get("normals")
    if args.slope:
        n_c = len(contacts if contacts is not None else robot.spec.contact_frames)
        normals = np.tile(slope_normal(np.deg2rad(args.slope)), (n_c, 1))
    if "tau" in raw:
        state = make_state(robot, raw["q"], raw["tau"], raw.get("lam"), contacts, mu, normals)
        return state, "given state"
    return static_equilibrium(
        robot, raw["q"], contacts, mu, normals
    ), "static equilibrium, minimum-norm forces"


EQUILIBRIUM_TOL = 1e-6
"""[N, N·m] A larger static residual flags a state that is not at rest."""


def _result_rows(state, result, true, residual: float) -> list[tuple]:
    rows = [
        ("rho [N]", result.rho),
        ("status", result.status),
        ("frame", result.frame),
        ("contacts", " ".join(result.contacts) or "-"),
        ("mu", state.mu if result.contacts else "- (no contacts)"),
        ("iterations", result.iterations),
        ("Clarabel status, duality gap [N]", f"{result.solver_status or '-'}, {result.duality_gap:.2e}"),
        ("primal / dual residual", f"{result.primal_residual:.2e} / {result.dual_residual:.2e}"),
        ("Clarabel solve time [ms]", result.solve_time * 1e3),
        ("affine SUF total time [ms]", result.wall_time * 1e3),
        ("static equilibrium residual [N, N·m]", f"{residual:.3g}"),
    ]
    if true is not None:
        rows += [
            ("true SUF ρ* lower / upper [N] (§3.2)", f"{true.lower:.3f} / {true.upper:.3f}"),
            ("ρ* status, LPs, time [ms]", f"{true.status}, {true.lps}, {1e3 * true.wall_time:.1f}"),
            ("worst direction", " ".join(f"{x:+.3f}" for x in true.worst_direction)),
        ]
    return rows


def _print_explanations(result, locks) -> None:
    if result.violations:
        print("\nThe state violates:\n" + "\n".join(f"- {v}" for v in result.violations))
    if result.binding:
        print("\nBinding constraints (dρ/d margin: N of SUF per N·m of torque or N of force margin):\n")
        print(
            markdown_table(("constraint", "dρ/d margin"), [(b.name, b.sensitivity) for b in result.binding])
        )
    if locks:
        print("\nLimb lock (thesis 5.4.4): SUF with one contact limb unable to react:\n")
        rows = [(lk.contact, lk.rho, f"{100 * lk.drop(result.rho):.1f} %") for lk in locks]
        print(markdown_table(("locked limb", "rho [N]", "drop"), rows))


def _payload(robot, state, result, true, locks, residual: float) -> dict:
    stars = None if true is None else {"lower": true.lower, "upper": true.upper, "status": true.status,
                                       "lps": true.lps}  # fmt: skip
    return {
        "robot": robot.name, "rho": result.rho, "status": result.status, "iterations": result.iterations,
        "solve_time": result.solve_time, "binding": [b.__dict__ for b in result.binding],
        "violations": list(result.violations), "limb_lock": [lk.__dict__ for lk in locks],
        "true_suf": stars, "equilibrium_residual": residual, "state": state.to_dict(),
    }  # fmt: skip


def cmd_suf(args: argparse.Namespace) -> int:
    """Print the affine SUF of the nominal stance or of a state file (and ρ*, limb lock, JSON)."""
    from trajopt.model.equilibrium import static_residual
    from trajopt.suf.affine import SufBatchSolver
    from trajopt.suf.limb_lock import limb_lock_analysis
    from trajopt.suf.rho_star import true_suf_of_state

    robot = load_robot(_robot_name(args))
    state, origin = _state_from_args(robot, args)
    solver = SufBatchSolver(robot, args.frame)
    result = solver.solve(state)
    true = true_suf_of_state(robot, state, args.tol, frame=args.frame) if args.true and result.ok else None
    locks = limb_lock_analysis(solver, state) if args.limb_lock and result.ok else []
    where = Path(args.state).name if args.state else "nominal stance"
    print(f"Affine SUF (docs/DESIGN.md §3.1) of {robot.name}, {where} ({origin})\n")
    residual = static_residual(robot, state)
    print(markdown_table(("quantity", "value"), _result_rows(state, result, true, residual)))
    if residual > EQUILIBRIUM_TOL * max(1.0, float(abs(state.tau).max(initial=0.0))):
        print(f"\nnote: the state is not in static equilibrium (residual {residual:.3g} N, N·m): its forces "
              "accelerate it, and its SUF is that of the moving state they imply")  # fmt: skip
    _print_explanations(result, locks)
    best = _best_forces(robot, state, args.frame) if args.best_forces else None
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(
            json.dumps({**_payload(robot, state, result, true, locks, residual),
                        **({"best_forces": best} if best is not None else {})}, indent=2) + "\n"
        )  # fmt: skip
    return 0 if result.ok and (best is None or best["status"] == "solved") else 1


def _best_forces(robot, state, frame) -> dict:
    """Print ``ρ_best`` of the state's configuration and the forces that reach it (DESIGN §3.5)."""
    from trajopt.suf.best_forces import best_force_suf

    best = best_force_suf(robot, state.q, state.contacts, state.mu, state.normals, frame)
    print(f"\nBest-force SUF (docs/DESIGN.md §3.5): {best.rho:.3f} N ({best.status}); the forces and torques "
          "of this configuration that reach it:\n")  # fmt: skip
    if not best.ok:
        return {"rho": best.rho, "status": best.status}

    def forces(lam, i: int) -> str:
        return " ".join(f"{x:+.2f}" for x in lam[3 * i : 3 * i + 3])

    rows = [(c, forces(best.state.lam, i), forces(state.lam, i)) for i, c in enumerate(state.contacts)]
    print(markdown_table(("contact", "best λ [N]", "this state's λ [N]"), rows))
    return {"rho": best.rho, "status": best.status, "state": best.state.to_dict()}


def register(sub, bench_sub) -> None:
    """Add ``suf suf``."""
    p = sub.add_parser("suf", help="affine SUF of the nominal stance or of a state JSON")
    p.add_argument("--robot", help=f"{ROBOT_HELP} (default: the robot named in a --state file that "
                   f"--json wrote, else {DEFAULT_ROBOT})")  # fmt: skip
    p.add_argument("--state", help="JSON with q and optional tau, lam, contacts, mu, normals, or the file "
                   "--json writes; without tau, forces and torques come from static equilibrium")  # fmt: skip
    p.add_argument("--contacts", help="comma-separated contact frames (default: all)")
    p.add_argument("--mu", type=bounded_float(0.0, MU_MAX, strict=True),
                   help="friction coefficient (default: the robot's)")  # fmt: skip
    p.add_argument("--slope", type=finite_float, default=0.0, help="ground slope [deg] for every contact")
    p.add_argument("--frame", help="frame where the force acts (default: the EE)")
    p.add_argument("--limb-lock", action="store_true", help="also lock each contact limb in turn")
    p.add_argument(
        "--true", action="store_true", help="also certify bounds of the true SUF ρ* (docs/DESIGN.md §3.2)"
    )
    p.add_argument(
        "--tol",
        type=positive_float,
        default=DEFAULTS.rho_star_tol,
        help="--true: gap upper − lower to stop at [N]",
    )
    p.add_argument("--best-forces", action="store_true", help="also the best-force SUF of the configuration: "
                   "the affine SUF maximised over the contact forces (docs/DESIGN.md §3.5)")  # fmt: skip
    p.add_argument("--json", help="also write the result to this JSON file")
    p.add_argument("--overwrite", action="store_true", help="replace an existing --json file")
    p.set_defaults(func=cmd_suf, outputs={"json": "file"})
