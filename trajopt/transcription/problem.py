"""Direct transcription (``docs/DESIGN.md`` §4): ``build_problem`` returns the NLP as inspectable data.

Variables, stacked in this order: ``Q`` (n_q × M), ``V`` (n_v × M), ``T`` (n_j × M−1),
``L`` (3 n_c × M−1, every contact frame; swing feet bounded to 0), then the objective's own
variables (``suf-exact``: ``RHO`` 1 × M−1 and ``K`` 9 n_c × M−1), then for free footholds
``F`` (2 × n_c), then variables an objective adds last (the lifted layers of a surrogate).
``v_M = 0`` makes ``q_M = q_{M−1}``, so every kinematic constraint of the last knot is
placed on the one before it (keeping the constraint Jacobian full rank).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from surrogate.errors import InvalidTask
from trajopt.model.contacts import stance_rows
from trajopt.model.kinematics import frame_positions
from trajopt.model.robots import REGISTERED, Robot
from trajopt.model.stances import nominal_on_slope
from trajopt.model.symbolic import SymbolicRobot
from trajopt.transcription.builder import Block, Builder, Context, stance_groups
from trajopt.transcription.constraints.contacts import constrain_feet, constrain_friction
from trajopt.transcription.constraints.dynamics import DYNAMICS, constrain_dynamics
from trajopt.transcription.constraints.end_effector import constrain_end_effector
from trajopt.transcription.knots.assembly import MappedRows, selection_index
from trajopt.transcription.knots.store import KnotFunctions
from trajopt.transcription.objectives.configured import SURROGATE_FORMS as SURROGATE_FORMS
from trajopt.transcription.objectives.configured import ConfiguredObjective
from trajopt.transcription.tasks import Task

BASE_SPEED = 2.0
"""Bound [m/s, rad/s] on the base velocity coordinates."""


@dataclass
class TrajOptProblem:
    """The NLP ``min f(x) s.t. lbg ≤ g(x) ≤ ubg, lbx ≤ x ≤ ubx`` and how to read it."""

    robot: Robot
    task: Task
    objective: str
    dynamics: str
    x: ca.MX
    f: ca.MX
    g: ca.MX
    lbx: np.ndarray
    ubx: np.ndarray
    lbg: np.ndarray
    ubg: np.ndarray
    x0: np.ndarray
    layout: dict[str, tuple[int, tuple[int, int]]]
    """Variable block → (offset, shape); blocks are column-major matrices."""
    blocks: list[Block]
    q_init: np.ndarray
    normals: np.ndarray
    mu: float
    ee_targets: dict[int, np.ndarray]
    build_time: float = 0.0
    options: dict = field(default_factory=dict)
    """The objective's own settings (for example ``directions`` of ``suf-vertex``)."""
    info: dict = field(default_factory=dict)
    """What an objective keeps for its warm start (for example ``lift``: ``x ↦`` lifted layers)."""
    functions: KnotFunctions | None = None
    """The knot functions the mapped rows use, and how they are evaluated."""
    mapped: list[MappedRows] = field(default_factory=list)
    """The rows of ``g`` that are knot functions mapped over knots."""
    remainder_rows: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    """The other rows of ``g``, in order; :attr:`remainder` holds them as one expression."""
    remainder: ca.MX = field(default_factory=lambda: ca.MX(0, 1))

    @property
    def knots(self) -> int:
        """Number of knots ``M``."""
        return self.task.knots

    def unpack(self, x: np.ndarray, name: str) -> np.ndarray:
        """One variable block of a solution vector, as its matrix."""
        offset, shape = self.layout[name]
        return np.asarray(x[offset : offset + shape[0] * shape[1]]).reshape(shape, order="F")

    def pack(self, x: np.ndarray, name: str, value: np.ndarray) -> None:
        """Write a block into ``x`` in place."""
        offset, shape = self.layout[name]
        x[offset : offset + shape[0] * shape[1]] = np.asarray(value, float).reshape(shape).ravel(order="F")

    def stance(self, k: int) -> tuple[str, ...]:
        """Feet in contact at knot ``k``."""
        return self.task.stance(self.robot, k)


def _check(robot: Robot, task: Task, surrogate, dynamics: str) -> None:
    if surrogate is not None and surrogate.robot != robot.name:
        raise InvalidTask(f"the surrogate is bound to {surrogate.robot}, not {robot.name}")
    if dynamics not in DYNAMICS:
        raise InvalidTask(f"dynamics must be one of {DYNAMICS}, got {dynamics!r}")
    written_for = REGISTERED.get(task.robot)
    if written_for is not None and written_for.floating_base != robot.spec.floating_base:
        raise InvalidTask(f"task {task.name} is written for {task.robot}, not for {robot.name}")
    for foot, _ in task.swing:
        if foot not in robot.spec.contact_frames:
            raise InvalidTask(f"task {task.name} swings {foot!r}; contacts: {robot.spec.contact_frames}")


def build_problem(
    robot: Robot,
    task: Task,
    objective: ConfiguredObjective | str = "torque",
    knots: int | None = None,
    dynamics: str = "inverse",
    functions: KnotFunctions | None = None,
) -> TrajOptProblem:
    """Transcribe ``task`` for ``robot`` with ``objective`` into a :class:`TrajOptProblem`.

    ``objective``: a ``ConfiguredObjective`` (its settings, and for ``suf-surrogate`` its
    surrogate, made for the same robot) or a registered name with no settings. ``functions``:
    the plan's knot functions (default: a new store for ``robot``).
    """
    start = time.perf_counter()
    configured = ConfiguredObjective.plain(objective)
    obj = configured.objective
    task = task.for_robot(robot)
    _check(robot, task, configured.surrogate, dynamics)
    if knots is not None:
        task = task.with_options(knots=knots)
    M = task.knots
    mu = task.mu if task.mu is not None else robot.spec.friction
    nq, nv, nj = robot.model.nq, robot.model.nv, robot.nj
    contacts = robot.spec.contact_frames
    normals = np.tile(task.normal(), (len(contacts), 1))
    q_init = _initial_configuration(robot, task)
    functions = functions if functions is not None else KnotFunctions.for_robot(robot)
    b = Builder()
    Q, V = b.variable("q", nq, M), b.variable("v", nv, M)
    T, L = b.variable("tau", nj, M - 1), b.variable("lam", 3 * len(contacts), M - 1)
    ctx = Context(robot, task, SymbolicRobot(robot), b, Q, V, T, L, mu, dynamics, configured, functions)
    obj.declare(ctx)
    F = b.variable("footholds", 2, len(contacts)) if task.free_footholds > 0 else None
    for stance, ks in stance_groups(range(M - 1), ctx.stance_of).items():
        lam = L[stance_rows(contacts, stance), :][:, ks]
        stance_normals = np.tile(task.normal(), (len(stance), 1))
        constrain_dynamics(ctx, stance, ks, lam)
        constrain_friction(ctx, stance, ks, lam, stance_normals)
        obj.constrain_interval(ctx, stance, ks, lam, stance_normals)
    data = robot.model.createData()
    feet0 = frame_positions(robot, data, q_init, contacts)
    constrain_feet(ctx, feet0, F)
    ee_targets = constrain_end_effector(ctx, data, q_init)
    f, info = obj.cost(ctx)

    x = ca.vertcat(*b.vars)
    problem = TrajOptProblem(
        robot=robot, task=task, objective=configured.name, dynamics=dynamics, x=x, f=f,
        g=ca.vertcat(*b.g), lbx=np.full(b.offset, -np.inf), ubx=np.full(b.offset, np.inf),
        lbg=np.concatenate(b.lbg), ubg=np.concatenate(b.ubg), x0=np.zeros(b.offset),
        layout=b.layout, blocks=b.blocks, q_init=q_init, normals=normals, mu=mu, ee_targets=ee_targets,
        options=configured.options, info=info, functions=functions, **_rows_of(b, x),
    )  # fmt: skip
    _set_bounds(problem, feet0)
    obj.set_bounds(problem)
    problem.build_time = time.perf_counter() - start
    return problem


def _initial_configuration(robot: Robot, task: Task) -> np.ndarray:
    try:
        return nominal_on_slope(robot, task.slope_deg)
    except ValueError as exc:
        raise InvalidTask(str(exc)) from exc


def _rows_of(b: Builder, x: ca.MX) -> dict:
    """The problem's ``mapped``, ``remainder_rows`` and ``remainder``."""
    rows = [np.arange(start, start + expr.shape[0]) for start, expr in b.remainder]
    return {
        "mapped": [MappedRows(m.name, m.start, m.function, selection_index(x, m.args), m.constants)
                   for m in b.mapped],  # fmt: skip
        "remainder_rows": np.concatenate(rows).astype(np.int64) if rows else np.zeros(0, dtype=np.int64),
        "remainder": ca.vertcat(*[expr for _, expr in b.remainder]),
    }


def _set_bounds(p: TrajOptProblem, feet0: np.ndarray) -> None:
    robot, task, M = p.robot, p.task, p.knots
    model = robot.model
    nb = robot.n_base
    j0 = 7 if nb else 0
    q_lo = np.tile(np.r_[np.full(j0, -np.inf), model.lowerPositionLimit[j0:]], (M, 1)).T
    q_hi = np.tile(np.r_[np.full(j0, np.inf), model.upperPositionLimit[j0:]], (M, 1)).T
    if nb:
        q_lo[3:7], q_hi[3:7] = -1.0, 1.0
    if not task.free_footholds > 0:
        q_lo[:, 0] = q_hi[:, 0] = p.q_init
    p.pack(p.lbx, "q", q_lo)
    p.pack(p.ubx, "q", q_hi)
    v_hi = np.r_[np.full(nb, BASE_SPEED), model.velocityLimit[nb:]]
    v_lo, v_up = np.tile(-v_hi, (M, 1)).T, np.tile(v_hi, (M, 1)).T
    v_lo[:, [0, M - 1]] = v_up[:, [0, M - 1]] = 0.0
    p.pack(p.lbx, "v", v_lo)
    p.pack(p.ubx, "v", v_up)
    tau = np.tile(robot.tau_max, (M - 1, 1)).T
    p.pack(p.lbx, "tau", -tau)
    p.pack(p.ubx, "tau", tau)
    contacts = robot.spec.contact_frames
    lam_lo, lam_hi = np.full((3 * len(contacts), M - 1), -np.inf), np.full((3 * len(contacts), M - 1), np.inf)
    for k in range(M - 1):
        swing = tuple(c for c in contacts if c not in p.stance(k))
        lam_lo[stance_rows(contacts, swing), k] = lam_hi[stance_rows(contacts, swing), k] = 0.0
    p.pack(p.lbx, "lam", lam_lo)
    p.pack(p.ubx, "lam", lam_hi)
    if "footholds" in p.layout:
        d = task.free_footholds
        p.pack(p.lbx, "footholds", feet0[:, :2].T - d)
        p.pack(p.ubx, "footholds", feet0[:, :2].T + d)
