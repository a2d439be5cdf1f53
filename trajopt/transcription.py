"""Solving a :class:`~trajopt.problem.TrajOptProblem` with IPOPT, and the warm-start chain.

``solve(problem, options)`` returns a :class:`TrajOptResult`; ``plan`` runs the thesis'
chain feasible → torque → suf-exact from a static-equilibrium initial guess (SPEC §4).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from trajopt.equilibrium import static_equilibrium
from trajopt.errors import EquilibriumInfeasible, SufError
from trajopt.kinematic_guess import kinematic_guess
from trajopt.kinematics import frame_positions as numeric_positions
from trajopt.problem import InvalidTask, TrajOptProblem, build_problem
from trajopt.robots import Robot
from trajopt.state import make_state
from trajopt.suf import SufBatchSolver
from trajopt.tasks import Task

SUCCESS = ("Solve_Succeeded", "Solved_To_Acceptable_Level")


class PlanFailed(SufError):
    """IPOPT ended without a feasible trajectory; holds the result and the worst constraints."""

    def __init__(self, result: TrajOptResult):
        self.result = result
        worst = ", ".join(f"{name} ({value:.3g})" for name, value in result.worst_constraints[:3])
        super().__init__(
            f"{result.objective} on {result.task} ended with {result.status} after {result.iterations} "
            f"iterations; most violated: {worst or 'none'}"
        )


@dataclass(frozen=True)
class SolveOptions:
    """IPOPT settings (exact Hessian, MUMPS)."""

    max_iter: int = 3000
    tol: float = 1e-6
    constr_viol_tol: float = 1e-8
    linear_solver: str = "mumps"
    print_level: int = 0
    expand: bool = True
    """Expand the MX graph to SX before solving (much faster evaluation)."""


@dataclass
class TrajOptResult:
    """One IPOPT solve: status, cost, timing and the solution split into blocks."""

    task: str
    objective: str
    status: str
    success: bool
    iterations: int
    wall_time: float
    """Seconds in ``solver(...)``, i.e. IPOPT including function evaluations."""
    setup_time: float
    """Seconds to build the problem and the solver (symbolic set-up)."""
    cost: float
    max_violation: float
    worst_constraints: list[tuple[str, float]]
    x: np.ndarray
    trajectory: dict[str, np.ndarray] = field(default_factory=dict)
    timings: dict = field(default_factory=dict)
    problem: TrajOptProblem | None = field(default=None, repr=False)

    @property
    def time_per_iteration(self) -> float:
        """Wall time per IPOPT iteration."""
        return self.wall_time / max(self.iterations, 1)


def _equilibrium_forces(problem: TrajOptProblem, q: np.ndarray, stance: tuple[str, ...]):
    """Torques and all-contact forces of static equilibrium at ``q`` (swing feet 0).

    If the stance alone cannot hold ``q`` still (three feet under the nominal CoM), the
    forces of the full stance are used with the swing feet zeroed: a guess, not a state.
    """
    robot = problem.robot
    contacts = robot.spec.contact_frames
    try:
        eq = static_equilibrium(robot, q, stance, problem.mu, problem.normals[: len(stance)])
        used = stance
    except EquilibriumInfeasible:
        try:
            eq = static_equilibrium(robot, q, contacts, problem.mu, problem.normals)
            used = contacts
        except EquilibriumInfeasible:
            eq = static_equilibrium(robot, problem.q_init, contacts, problem.mu, problem.normals)
            used = contacts
    full = np.zeros(3 * len(contacts))
    for i, c in enumerate(used):
        if c in stance:
            full[3 * contacts.index(c) : 3 * contacts.index(c) + 3] = eq.lam[3 * i : 3 * i + 3]
    return eq.tau, full


def initial_guess(problem: TrajOptProblem) -> np.ndarray:
    """Quasi-static guess: IK along the interpolated EE targets, static-equilibrium ``τ, λ``."""
    import pinocchio as pin

    robot, task, M, h = problem.robot, problem.task, problem.knots, problem.task.step
    x0 = np.zeros_like(problem.x0)
    contacts = robot.spec.contact_frames
    data = robot.model.createData()
    feet0 = numeric_positions(robot, data, problem.q_init, contacts)
    swing = {
        foot: (feet0[contacts.index(foot)] + task.swing_clearance * task.normal(), task.knot(at))
        for foot, at in task.swing
    }
    Q = kinematic_guess(robot, problem.q_init, problem.ee_targets, problem.stance, M, swing)
    V = np.zeros((robot.model.nv, M))
    for k in range(M - 2):
        V[:, k + 1] = pin.difference(robot.model, Q[:, k], Q[:, k + 1]) / h
    problem.pack(x0, "q", Q)
    problem.pack(x0, "v", V)
    tau = np.zeros((robot.nj, M - 1))
    lam = np.zeros((3 * len(contacts), M - 1))
    for k in range(M - 1):
        tau[:, k], lam[:, k] = _equilibrium_forces(problem, Q[:, k], problem.stance(k))
    problem.pack(x0, "tau", tau)
    problem.pack(x0, "lam", lam)
    if "footholds" in problem.layout:
        mid = 0.5 * (problem.unpack(problem.lbx, "footholds") + problem.unpack(problem.ubx, "footholds"))
        problem.pack(x0, "footholds", mid)
    return np.clip(x0, problem.lbx, problem.ubx)


def warm_start(problem: TrajOptProblem, previous: TrajOptResult) -> np.ndarray:
    """Initial point from a previous solution of the same task; SUF gains from the SUF solver."""
    x0 = initial_guess(problem)
    for name in ("q", "v", "tau", "lam", "footholds"):
        if name in problem.layout and name in previous.trajectory:
            problem.pack(x0, name, previous.trajectory[name])
    if "rho" in problem.layout:
        rho, K = suf_warm_start(problem, previous.trajectory)
        problem.pack(x0, "rho", rho[None, :])
        problem.pack(x0, "K", K)
    return lift(problem, np.clip(x0, problem.lbx, problem.ubx))


def lift(problem: TrajOptProblem, x0: np.ndarray) -> np.ndarray:
    """Set the surrogate's lifted layer variables to their values at ``x0`` (no-op otherwise)."""
    if problem.lifted is None:
        return x0
    x0 = x0.copy()
    for layer, value in enumerate(problem.lifted(x0) if problem.lifted.n_out() > 1 else [problem.lifted(x0)]):
        problem.pack(x0, f"surrogate_z{layer}", np.array(value))
    return x0


def suf_warm_start(problem: TrajOptProblem, traj: dict[str, np.ndarray]):
    """``ρ_k, K̄_λ,k`` of the affine SUF at every knot of a trajectory (0 where invalid)."""
    robot, M = problem.robot, problem.knots
    contacts = robot.spec.contact_frames
    nc = len(contacts)
    solver = SufBatchSolver(robot)
    rho, K = np.zeros(M - 1), np.zeros((9 * nc, M - 1))
    for k in range(M - 1):
        stance = problem.stance(k)
        rows = [3 * contacts.index(c) + r for c in stance for r in range(3)]
        state = make_state(
            robot, traj["q"][:, k], traj["tau"][:, k], traj["lam"][rows, k], stance, problem.mu,
            problem.normals[: len(stance)],
        )  # fmt: skip
        res = solver.solve(state, explain=False)
        if res.ok:
            rho[k] = res.rho
            Kbar = np.zeros((3 * nc, 3))
            Kbar[rows] = res.K_lambda_bar
            K[:, k] = Kbar.ravel(order="F")
    return rho, K


def _solver(problem: TrajOptProblem, options: SolveOptions) -> ca.Function:
    opts = {
        "ipopt.max_iter": options.max_iter,
        "ipopt.tol": options.tol,
        "ipopt.constr_viol_tol": options.constr_viol_tol,
        "ipopt.linear_solver": options.linear_solver,
        "ipopt.print_level": options.print_level,
        "ipopt.sb": "yes",
        "ipopt.hessian_approximation": "exact",
        "ipopt.mu_strategy": "adaptive",
        "print_time": False,
        "expand": options.expand,
    }
    return ca.nlpsol("trajopt", "ipopt", {"x": problem.x, "f": problem.f, "g": problem.g}, opts)


def solve(
    problem: TrajOptProblem, options: SolveOptions | None = None, x0: np.ndarray | None = None
) -> TrajOptResult:
    """Solve with IPOPT from ``x0`` (default: :func:`initial_guess`)."""
    options = options or SolveOptions()
    start = time.perf_counter()
    solver = _solver(problem, options)
    setup = time.perf_counter() - start + problem.build_time
    x0 = lift(problem, initial_guess(problem)) if x0 is None else x0
    start = time.perf_counter()
    sol = solver(x0=x0, lbx=problem.lbx, ubx=problem.ubx, lbg=problem.lbg, ubg=problem.ubg)
    wall = time.perf_counter() - start
    stats = solver.stats()
    x = np.array(sol["x"]).ravel()
    g = np.array(sol["g"]).ravel()
    viol = np.maximum(problem.lbg - g, 0) + np.maximum(g - problem.ubg, 0)
    worst = sorted(
        (
            (blk.name, float(viol[blk.start : blk.stop].max()))
            for blk in problem.blocks
            if blk.stop > blk.start
        ),
        key=lambda item: -item[1],
    )
    traj = {name: problem.unpack(x, name) for name in problem.layout}
    timings = {k: v for k, v in stats.items() if k.startswith("t_wall_") or k.startswith("n_call_")}
    return TrajOptResult(
        task=problem.task.name, objective=problem.objective, status=stats["return_status"],
        success=stats["return_status"] in SUCCESS, iterations=int(stats["iter_count"]), wall_time=wall,
        setup_time=setup, cost=float(sol["f"]), max_violation=float(viol.max(initial=0.0)),
        worst_constraints=[w for w in worst if w[1] > 0], x=x, trajectory=traj, timings=timings,
        problem=problem,
    )  # fmt: skip


CHAIN = {
    "feasible": (),
    "torque": ("feasible",),
    "suf-exact": ("feasible", "torque"),
    "suf-surrogate": ("feasible", "torque"),
}


def plan(
    robot: Robot,
    task: Task,
    objective: str,
    knots: int | None = None,
    dynamics: str = "inverse",
    options: SolveOptions | None = None,
    surrogate=None,
) -> list[TrajOptResult]:
    """The warm-start chain ending in ``objective``; raises :class:`PlanFailed` on failure.

    ``surrogate`` (a :class:`~trajopt.surrogate_cost.SurrogateCost`) is used by the final
    ``suf-surrogate`` solve only.
    """
    if objective not in CHAIN:
        raise InvalidTask(f"unknown objective {objective!r}; choose one of {', '.join(CHAIN)}")
    results: list[TrajOptResult] = []
    for name in (*CHAIN[objective], objective):
        results.append(solve_stage(robot, task, name, results[-1] if results else None, knots, dynamics,
                                   options, surrogate))  # fmt: skip
    return results


def solve_stage(
    robot: Robot,
    task: Task,
    objective: str,
    previous: TrajOptResult | None,
    knots: int | None = None,
    dynamics: str = "inverse",
    options: SolveOptions | None = None,
    surrogate=None,
) -> TrajOptResult:
    """One solve of the chain, warm-started from ``previous``; raises :class:`PlanFailed`."""
    model = surrogate if objective == "suf-surrogate" else None
    problem = build_problem(robot, task, objective, knots, dynamics, model)
    result = solve(problem, options, warm_start(problem, previous) if previous is not None else None)
    if not result.success:
        raise PlanFailed(result)
    return result
