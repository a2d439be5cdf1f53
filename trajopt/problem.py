"""Direct transcription (SPEC §4): ``build_problem`` returns the NLP as inspectable data.

Variables, stacked in this order: ``Q`` (n_q × M), ``V`` (n_v × M), ``T`` (n_j × M−1),
``L`` (3 n_c × M−1, every contact frame; swing feet bounded to 0), then for ``suf-exact``
``RHO`` (1 × M−1) and ``K`` (9 n_c × M−1, ``vec(K̄_λ)``), then for free footholds ``F``
(2 × n_c). ``v_{M}`` = 0 makes ``q_M = q_{M−1}``, so every kinematic constraint of the last
knot is placed on the one before it (keeping the constraint Jacobian full rank).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import casadi as ca
import numpy as np
import pinocchio as pin

from surrogate.casadi_export import activation
from trajopt import knot_functions as kf
from trajopt.errors import SufError
from trajopt.kinematics import frame_positions as numeric_frame_positions
from trajopt.robots import REGISTERED, Robot
from trajopt.stances import nominal_on_slope
from trajopt.symbolic import SymbolicRobot
from trajopt.tasks import Task

OBJECTIVES = ("feasible", "torque", "suf-exact", "suf-surrogate")
TORQUE_REGULARISER = 1e-3
"""Weight of the torque cost inside ``suf-exact``: the max-SUF optimum is not unique once
ρ reaches a cap no motion can move, and this picks the least-effort one. Measured on
pick-place (21 / 41 knots): 1e-3 took 69 / 78 IPOPT iterations for a mean SUF of 62.1 /
63.7 N; 3e-4 took 97 / 221 for 64.0 / 65.8 N; 1e-5 took 1012 iterations at 21 knots."""
BASE_SPEED = 2.0
"""Bound [m/s, rad/s] on the base velocity coordinates."""


class InvalidTask(SufError, ValueError):
    """A task that does not fit the robot (unknown foot, objective, or option)."""


@dataclass
class Block:
    """A named range of constraint rows with bounds."""

    name: str
    start: int
    stop: int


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
    info: dict = field(default_factory=dict)
    lifted: ca.Function | None = None
    """suf-surrogate: ``x ↦`` the network's hidden pre-activations ``Z_l`` consistent with ``x``
    (for warm starts of the lifted variables)."""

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


class _Builder:
    """Accumulates variables, constraints and bounds; used only by :func:`build_problem`."""

    def __init__(self):
        self.vars, self.layout, self.offset = [], {}, 0
        self.g, self.lbg, self.ubg, self.blocks, self.rows = [], [], [], [], 0

    def variable(self, name: str, rows: int, cols: int) -> ca.MX:
        sym = ca.MX.sym(name, rows, cols)
        self.vars.append(ca.vec(sym))
        self.layout[name] = (self.offset, (rows, cols))
        self.offset += rows * cols
        return sym

    def constrain(self, name: str, expr: ca.MX, lb: float | np.ndarray, ub: float | np.ndarray) -> None:
        expr = ca.vec(expr)
        n = expr.shape[0]
        if n == 0:
            return
        self.g.append(expr)
        self.lbg.append(np.broadcast_to(lb, (n,)).astype(float))
        self.ubg.append(np.broadcast_to(ub, (n,)).astype(float))
        self.blocks.append(Block(name, self.rows, self.rows + n))
        self.rows += n


def _contact_rows(robot: Robot, stance: tuple[str, ...], per_contact: int) -> list[int]:
    """Row indices of the stance feet inside a per-contact stacked variable."""
    allc = robot.spec.contact_frames
    return [per_contact * allc.index(c) + r for c in stance for r in range(per_contact)]


def _k_rows(robot: Robot, stance: tuple[str, ...]) -> list[int]:
    """Rows of ``vec(K̄_λ)`` (3 n_c × 3, column-major) that belong to the stance feet."""
    m = 3 * len(robot.spec.contact_frames)
    feet = _contact_rows(robot, stance, 3)
    return [j * m + r for j in range(3) for r in feet]


def _groups(problem_knots: range, stance_of) -> dict[tuple[str, ...], list[int]]:
    groups: dict[tuple[str, ...], list[int]] = {}
    for k in problem_knots:
        groups.setdefault(stance_of(k), []).append(k)
    return groups


@dataclass
class _Context:
    """What the constraint adders of :func:`build_problem` share."""

    robot: Robot
    task: Task
    sym: SymbolicRobot
    b: _Builder
    Q: ca.MX
    V: ca.MX
    T: ca.MX
    L: ca.MX
    RHO: ca.MX | None
    K: ca.MX | None
    F: ca.MX | None
    mu: float
    dynamics: str
    stance_of: object


def _add_interval_constraints(c: _Context) -> None:
    """Dynamics defects, pyramids and (suf-exact) SUF constraints on knots 1 … M−1."""
    robot, task, M = c.robot, c.task, c.task.knots
    for stance, ks in _groups(range(M - 1), c.stance_of).items():
        ks_next = [k + 1 for k in ks]
        lam = c.L[_contact_rows(robot, stance, 3), :][:, ks]
        fun = kf.dynamics_defect(c.sym, stance, task.step, c.dynamics).map(len(ks))
        args = (c.Q[:, ks], c.V[:, ks], c.Q[:, ks_next], c.V[:, ks_next], c.T[:, ks], lam)
        c.b.constrain(f"dynamics {'+'.join(stance) or 'fixed'}", fun(*args), 0.0, 0.0)
        normals = np.tile(task.normal(), (len(stance), 1))
        if stance:
            pyr = kf.contact_constraints(c.sym, stance, normals, c.mu).map(len(ks))
            c.b.constrain(f"friction {'+'.join(stance)}", pyr(c.Q[:, ks], lam), -np.inf, 0.0)
        if c.RHO is not None:
            suf = kf.suf_constraints(c.sym, stance, normals, c.mu, robot.spec.ee_frame)
            n_base_rows, n_rows = 3 * robot.n_base, suf.size1_out(0)
            lb = np.r_[np.zeros(n_base_rows), np.full(n_rows - n_base_rows, -np.inf)]
            K = c.K[_k_rows(robot, stance), :][:, ks]
            out = suf.map(len(ks))(c.Q[:, ks], c.T[:, ks], lam, c.RHO[:, ks], K)
            c.b.constrain("suf", out, np.tile(lb, len(ks)), np.zeros(n_rows * len(ks)))


def _add_feet_constraints(c: _Context, feet0: np.ndarray) -> None:
    """Stance feet at their footholds (fixed, or the ``footholds`` variables), swing clearance."""
    robot, task, M, F = c.robot, c.task, c.task.knots, c.F
    contacts = robot.spec.contact_frames
    foot_knots = range(0 if F is not None else 1, M - 1)
    for stance, ks in _groups(foot_knots, c.stance_of).items():
        if not stance:
            continue
        pos = kf.frame_positions(c.sym, stance).map(len(ks))(c.Q[:, ks])
        if F is None:
            target = np.concatenate([feet0[contacts.index(f)] for f in stance])
            c.b.constrain("stance feet", pos - np.tile(target[:, None], (1, len(ks))), 0.0, 0.0)
            continue
        rows = []
        for i, foot in enumerate(stance):
            ci = contacts.index(foot)
            rows += [pos[3 * i, :] - F[0, ci], pos[3 * i + 1, :] - F[1, ci], pos[3 * i + 2, :] - feet0[ci, 2]]
        c.b.constrain("stance feet", ca.vertcat(*rows), 0.0, 0.0)
    for foot, _ in task.swing:
        lifted = kf.frame_positions(c.sym, (foot,))(c.Q[:, M - 2]) - feet0[contacts.index(foot)]
        c.b.constrain(
            f"swing clearance {foot}", ca.dot(ca.DM(task.normal()), lifted), task.swing_clearance, np.inf
        )
    if F is not None:
        c.b.constrain("base quaternion norm", ca.sumsqr(c.Q[3:7, 0]), 1.0, 1.0)


def _add_ee_constraints(c: _Context, data, q_init: np.ndarray) -> dict[int, np.ndarray]:
    """EE positions, plane and orientation holds; returns the required positions by knot."""
    robot, task, M = c.robot, c.task, c.task.knots
    pose = kf.ee_pose_error(c.sym, robot.spec.ee_frame, _ee_rotation(robot, data, q_init))
    p0 = numeric_frame_positions(robot, data, q_init, (robot.spec.ee_frame,))[0]
    targets = {min(k, M - 2): p for k, p in task.ee_positions(p0).items()}
    orient = {min(task.knot(t.at), M - 2) for t in task.targets if t.hold_orientation}
    for k in range(1, M - 1):
        p, err = pose(c.Q[:, k])
        if k in targets:
            c.b.constrain(f"EE position k={k}", p - targets[k], 0.0, 0.0)
        elif task.plane:
            c.b.constrain(f"EE plane k={k}", p[2] - p0[2], 0.0, 0.0)
        if k in orient:
            c.b.constrain(f"EE orientation k={k}", err, 0.0, 0.0)
    return targets


def build_problem(
    robot: Robot,
    task: Task,
    objective: str = "torque",
    knots: int | None = None,
    dynamics: str = "inverse",
    surrogate=None,
) -> TrajOptProblem:
    """Transcribe ``task`` for ``robot`` with ``objective`` (SPEC §4) into a :class:`TrajOptProblem`.

    ``suf-surrogate`` needs ``surrogate``, a :class:`~trajopt.surrogate_cost.SurrogateCost`
    for the same robot.
    """
    start = time.perf_counter()
    if objective not in OBJECTIVES:
        raise InvalidTask(f"unknown objective {objective!r}; choose one of {', '.join(OBJECTIVES)}")
    if (objective == "suf-surrogate") != (surrogate is not None):
        raise InvalidTask("the suf-surrogate objective needs a surrogate (--checkpoint); no other uses one")
    if surrogate is not None and surrogate.robot.name != robot.name:
        raise InvalidTask(f"the surrogate is bound to {surrogate.robot.name}, not {robot.name}")
    if dynamics not in ("inverse", "forward"):
        raise InvalidTask("dynamics must be 'inverse' or 'forward'")
    written_for = REGISTERED.get(task.robot)
    if written_for is not None and written_for.floating_base != robot.spec.floating_base:
        raise InvalidTask(f"task {task.name} is written for {task.robot}, not for {robot.name}")
    for foot, _ in task.swing:
        if foot not in robot.spec.contact_frames:
            raise InvalidTask(f"task {task.name} swings {foot!r}; contacts: {robot.spec.contact_frames}")
    if knots is not None:
        task = task.with_options(knots=knots)
    M = task.knots
    mu = task.mu if task.mu is not None else robot.spec.friction
    sym = SymbolicRobot(robot)
    nq, nv, nj = robot.model.nq, robot.model.nv, robot.nj
    contacts = robot.spec.contact_frames
    nc = len(contacts)
    normals = np.tile(task.normal(), (nc, 1))
    try:
        q_init = nominal_on_slope(robot, task.slope_deg)
    except ValueError as exc:
        raise InvalidTask(str(exc)) from exc

    b = _Builder()
    Q, V = b.variable("q", nq, M), b.variable("v", nv, M)
    T, L = b.variable("tau", nj, M - 1), b.variable("lam", 3 * nc, M - 1)
    exact = objective == "suf-exact"
    RHO = b.variable("rho", 1, M - 1) if exact else None
    K = b.variable("K", 9 * nc, M - 1) if exact else None
    F = b.variable("footholds", 2, nc) if task.free_footholds > 0 else None

    def stance_of(k: int) -> tuple[str, ...]:
        return task.stance(robot, k)

    ctx = _Context(robot, task, sym, b, Q, V, T, L, RHO, K, F, mu, dynamics, stance_of)
    _add_interval_constraints(ctx)
    data = robot.model.createData()
    feet0 = numeric_frame_positions(robot, data, q_init, contacts)
    _add_feet_constraints(ctx, feet0)
    ee_targets = _add_ee_constraints(ctx, data, q_init)

    torque_cost = (ca.sumsqr(T) + ca.sumsqr(L)) / (M - 1)
    lifted_values = []
    if objective == "feasible":
        f = ca.MX(0)
    elif objective == "torque":
        f = torque_cost
    elif objective == "suf-surrogate":
        total, lifted_values = _surrogate_sum(surrogate, ctx)
        f = -total / (M - 1) + TORQUE_REGULARISER * torque_cost
    else:
        f = -ca.sum2(RHO) / (M - 1) + TORQUE_REGULARISER * torque_cost

    x = ca.vertcat(*b.vars)
    lbx, ubx = np.full(b.offset, -np.inf), np.full(b.offset, np.inf)
    problem = TrajOptProblem(
        robot=robot, task=task, objective=objective, dynamics=dynamics, x=x, f=f,
        g=ca.vertcat(*b.g), lbx=lbx, ubx=ubx,
        lbg=np.concatenate(b.lbg), ubg=np.concatenate(b.ubg), x0=np.zeros(b.offset),
        layout=b.layout, blocks=b.blocks, q_init=q_init, normals=normals, mu=mu, ee_targets=ee_targets,
    )  # fmt: skip
    if lifted_values:
        problem.lifted = ca.Function("surrogate_lift", [x], lifted_values)
    _set_bounds(problem, feet0)
    problem.build_time = time.perf_counter() - start
    return problem


def _surrogate_sum(surrogate, c: _Context):
    """``Σ_k ρ̂(q_k, τ_k, λ_k)`` over knots 0 … M−2 (SPEC §4, suf-surrogate), lifted.

    Each hidden layer's pre-activations become variables ``Z_l`` (one column per knot)
    with the equality ``Z_l = W_l σ(Z_{l−1}) + b_l``. At a feasible point this is exactly
    the network; its derivatives stay small and sparse (the Hessian of the layers is
    diagonal), where the nested network's exact Hessian is dense and costly in SX.
    Returns the sum and a function ``x ↦ (Z_l)`` giving the consistent lifted values.
    """
    arrays = surrogate.arrays
    features = surrogate.feature_function()
    frames = c.robot.spec.contact_frames
    normals = np.tile(c.task.normal(), len(frames))
    K = c.task.knots - 1
    columns = []
    for k in range(K):
        mask = [float(f in c.stance_of(k)) for f in frames]
        columns.append(features(c.Q[:, k], c.T[:, k], c.L[:, k], mask, normals, c.mu))
    ones = ca.DM.ones(1, K)
    F = ca.horzcat(*columns)
    lifted = nested = (F - ca.DM(arrays.x_mean) @ ones) / (ca.DM(arrays.x_std) @ ones)
    values = []
    *hidden, (W_out, b_out) = list(zip(arrays.weights, arrays.biases))
    for layer, (W, b) in enumerate(hidden):
        Z = c.b.variable(f"surrogate_z{layer}", W.shape[0], K)
        c.b.constrain(f"surrogate layer {layer}", Z - (ca.DM(W) @ lifted + ca.DM(b) @ ones), 0.0, 0.0)
        nested_z = ca.DM(W) @ nested + ca.DM(b) @ ones
        values.append(nested_z)
        lifted, nested = (
            activation(arrays.config.activation, Z),
            activation(arrays.config.activation, nested_z),
        )
    rho = arrays.y_mean + arrays.y_std * (ca.DM(W_out) @ lifted + ca.DM(b_out) @ ones)
    return ca.sum2(rho), values


def _ee_rotation(robot: Robot, data, q: np.ndarray) -> np.ndarray:
    pin.framesForwardKinematics(robot.model, data, q)
    return np.array(data.oMf[robot.frame_id(robot.spec.ee_frame)].rotation)


def _set_bounds(p: TrajOptProblem, feet0: np.ndarray) -> None:
    robot, task, M = p.robot, p.task, p.knots
    model = robot.model
    nb = robot.n_base
    free_start = task.free_footholds > 0
    q_lo = np.tile(
        np.r_[np.full(7 if nb else 0, -np.inf), model.lowerPositionLimit[7 if nb else 0 :]], (M, 1)
    ).T
    q_hi = np.tile(
        np.r_[np.full(7 if nb else 0, np.inf), model.upperPositionLimit[7 if nb else 0 :]], (M, 1)
    ).T
    if nb:
        q_lo[3:7], q_hi[3:7] = -1.0, 1.0
    if not free_start:
        q_lo[:, 0] = q_hi[:, 0] = p.q_init
    p.pack(p.lbx, "q", q_lo)
    p.pack(p.ubx, "q", q_hi)
    v_hi = np.r_[np.full(nb, BASE_SPEED), model.velocityLimit[nb:]]
    v_lo = np.tile(-v_hi, (M, 1)).T
    v_up = np.tile(v_hi, (M, 1)).T
    v_lo[:, [0, M - 1]] = v_up[:, [0, M - 1]] = 0.0
    p.pack(p.lbx, "v", v_lo)
    p.pack(p.ubx, "v", v_up)
    tau = np.tile(robot.tau_max, (M - 1, 1)).T
    p.pack(p.lbx, "tau", -tau)
    p.pack(p.ubx, "tau", tau)
    nc = len(robot.spec.contact_frames)
    lam_lo, lam_hi = np.full((3 * nc, M - 1), -np.inf), np.full((3 * nc, M - 1), np.inf)
    k_lo, k_hi = np.full((9 * nc, M - 1), -np.inf), np.full((9 * nc, M - 1), np.inf)
    for k in range(M - 1):
        stance = p.stance(k)
        for c, name in enumerate(robot.spec.contact_frames):
            if name not in stance:
                lam_lo[3 * c : 3 * c + 3, k] = lam_hi[3 * c : 3 * c + 3, k] = 0.0
                for j in range(3):
                    rows = slice(j * 3 * nc + 3 * c, j * 3 * nc + 3 * c + 3)
                    k_lo[rows, k] = k_hi[rows, k] = 0.0
    p.pack(p.lbx, "lam", lam_lo)
    p.pack(p.ubx, "lam", lam_hi)
    if "rho" in p.layout:
        p.pack(p.lbx, "rho", np.zeros((1, M - 1)))
        p.pack(p.lbx, "K", k_lo)
        p.pack(p.ubx, "K", k_hi)
    if "footholds" in p.layout:
        d = task.free_footholds
        p.pack(p.lbx, "footholds", feet0[:, :2].T - d)
        p.pack(p.ubx, "footholds", feet0[:, :2].T + d)
