"""What a saved trajectory's robustness looks like, knot by knot (``suf analyze``).

From a :class:`~trajopt.transcription.trajectory.Trajectory` (a ``trajectory.npz`` of
``suf plan``) it computes, with the exact solvers:
the affine SUF and the certified ρ* band (DESIGN §3.1–3.2), the limb-lock drop of each
contact limb (thesis 5.4.4, DESIGN §3.1), the affine SUF at other frames of the body
(DESIGN §3.3), and the force polytope ``F`` at one knot (radial LPs over a sphere of
directions, DESIGN §3.2). :mod:`trajopt.reports.analysis_views` draws them.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial import ConvexHull

from surrogate.errors import BadTrajectory
from trajopt.model.robots import Robot, RobotSpec, frame_index, load_robot
from trajopt.model.state import StanceState, check_configuration
from trajopt.suf.affine import SufBatchSolver
from trajopt.suf.limb_lock import limb_lock_analysis
from trajopt.suf.rho_star import RadialLP, true_suf_of_state
from trajopt.transcription.trajectory import Trajectory


def load_trajectory(path: str | Path, robot: str | Path | None = None) -> tuple[Robot, Trajectory, str]:
    """A ``trajectory.npz`` of ``suf plan``, its robot, and a note when it is judged with another robot.

    The robot is rebuilt from the spec stored in the file (and its URDF must be unchanged),
    unless ``robot`` (a name or a ``.toml``) asks for another one: then the note says so.
    """
    traj = Trajectory.from_npz(path)
    if robot is None:
        built = load_robot(RobotSpec.from_dict(traj.robot_spec))
        if traj.urdf_sha256 and built.urdf_sha256 != traj.urdf_sha256:
            raise BadTrajectory(
                f"{path}: the URDF of {built.name} changed since the plan was made "
                f"(SHA-256 {built.urdf_sha256[:12]}…, the file says {traj.urdf_sha256[:12]}…)"
            )
        note = ""
    else:
        built = load_robot(robot)
        same = built.spec.as_dict() == traj.robot_spec and built.urdf_sha256 == traj.urdf_sha256
        note = (
            ""
            if same
            else (
                f"note: judged with the robot {built.name} given by --robot, which differs from "
                f"the {traj.robot} the trajectory was planned with"
            )
        )
    if traj.contacts != built.spec.contact_frames:
        raise BadTrajectory(f"{path}: contact frames {list(traj.contacts)} are not those of {built.name}")
    if traj.q.shape[1:] != (built.model.nq,):
        raise BadTrajectory(f"{path}: q has {traj.q.shape[1:]} entries per knot, {built.name} needs "
                            f"{built.model.nq}")  # fmt: skip
    for k, q in enumerate(traj.q):
        check_configuration(built, q, f"{path}: q at knot {k}")
    return built, traj, note


def default_frames(robot: Robot) -> tuple[str, ...]:
    """Frames along the EE's chain: a third, two thirds and the EE (and the base if floating)."""
    model = robot.model
    joint = model.frames[frame_index(model, robot.spec.ee_frame)].parentJoint
    chain = []
    while joint > 0:
        chain.append(joint)
        joint = model.parents[joint]
    chain = chain[::-1][1 if robot.spec.floating_base else 0 :]  # drop the free flyer
    picks = [chain[len(chain) // 3], chain[(2 * len(chain)) // 3]]
    bodies = {f.parentJoint: f.name for f in model.frames if f.type.name == "BODY"}
    out = ["base"] if robot.spec.floating_base and model.existFrame("base") else []
    out += [bodies[j] for j in picks if j in bodies]
    return (*dict.fromkeys(out), robot.spec.ee_frame)


def force_frames(robot: Robot) -> tuple[str, ...]:
    """The frames a force can act at: body and operational frames that some joint moves."""
    kinds = ("BODY", "OP_FRAME")
    return tuple(f.name for f in robot.model.frames if f.parentJoint > 0 and f.type.name in kinds)


def check_frames(robot: Robot, frames: tuple[str, ...]) -> tuple[str, ...]:
    """``frames`` if each is in :func:`force_frames`; else :class:`BadTrajectory` listing the valid ones."""
    valid = force_frames(robot)
    unknown = [f for f in frames if f not in valid]
    if unknown:
        raise BadTrajectory(f"{robot.name} has no frame a force can act at named {', '.join(unknown)}; "
                            f"valid frames: {', '.join(valid)}")  # fmt: skip
    return frames


@dataclass(frozen=True)
class KnotPolytope:
    """``F`` at one knot: boundary points over a sphere of directions, and its hull."""

    knot: int
    points: np.ndarray
    """(n, 3) ``h_F(u) u`` [N]"""
    faces: np.ndarray
    """(f, 3) triangles of the convex hull of ``points``"""
    rho_affine: float
    rho_true: float


def fibonacci_sphere(n: int) -> np.ndarray:
    """``n`` near-uniform unit directions."""
    i = np.arange(n) + 0.5
    z = 1 - 2 * i / n
    phi = np.pi * (1 + 5**0.5) * i
    r = np.sqrt(1 - z**2)
    return np.column_stack([r * np.cos(phi), r * np.sin(phi), z])


def force_polytope(robot: Robot, state: StanceState, knot: int, directions: int = 400) -> KnotPolytope:
    """Sample ``F`` by radial LPs (DESIGN §3.2); raises :class:`BadTrajectory` if the state is invalid."""
    lp = RadialLP(robot, state, robot.spec.ee_frame)
    points = []
    for u in fibonacci_sphere(directions):
        r, status = lp.radius(u)
        if not np.isfinite(r):
            raise BadTrajectory(f"knot {knot}: radial LP failed ({status})")
        points.append(r * u)
    points = np.array(points)
    affine = SufBatchSolver(robot).solve(state).rho
    true = true_suf_of_state(robot, state)
    return KnotPolytope(knot, points, ConvexHull(points).simplices, float(affine), float(true.lower))


@dataclass(frozen=True)
class Analysis:
    """Every profile over the knots 0 … M−2 of one trajectory."""

    t: np.ndarray
    affine: np.ndarray
    true_bounds: np.ndarray
    """(K, 2) certified ρ* lower, upper."""
    limb_drop: dict[str, np.ndarray]
    """Contact → relative SUF drop when that limb is locked (NaN where it swings)."""
    frame_suf: dict[str, np.ndarray]
    """Frame → affine SUF of a force at that frame, per knot (the whole-body view, thesis §7.2.2)."""
    polytope: KnotPolytope


def analyse(
    robot: Robot, traj: Trajectory, frames: tuple[str, ...] = (), knot: int | None = None
) -> Analysis:
    """Compute :class:`Analysis`; ``knot`` defaults to the knot of smallest affine SUF."""
    frames = check_frames(robot, tuple(dict.fromkeys(frames))) if frames else default_frames(robot)
    states = traj.states(robot)
    solver = SufBatchSolver(robot)
    affine_results = solver.solve_many(states)
    affine = np.array([r.rho for r in affine_results])
    true = [true_suf_of_state(robot, s) for s in states]
    bounds = np.array([(r.lower, r.upper) if r.ok else (np.nan, np.nan) for r in true])
    drop = {c: np.full(len(states), np.nan) for c in robot.spec.contact_frames}
    for k, state in enumerate(states):
        if affine_results[k].ok:
            for lock in limb_lock_analysis(solver, state):
                drop[lock.contact][k] = lock.drop(affine[k])
    frame_suf = {}
    for f in frames:
        frame_solver = SufBatchSolver(robot, frame=f)
        frame_suf[f] = np.array([r.rho for r in frame_solver.solve_many(states)])
    if knot is None:
        knot = int(np.nanargmin(affine)) if np.isfinite(affine).any() else 0
    if not 0 <= knot < len(states):
        raise BadTrajectory(f"--knot {knot} is outside 0 … {len(states) - 1}")
    polytope = force_polytope(robot, states[knot], knot)
    return Analysis(traj.t[: len(states)], affine, bounds, drop, frame_suf, polytope)
