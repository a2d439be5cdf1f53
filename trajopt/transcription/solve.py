"""One IPOPT solve of a :class:`~trajopt.transcription.problem.TrajOptProblem`.

``solve(problem, options, x0, duals)`` returns a :class:`TrajOptResult`; the sequence of
solves of a plan (the warm-start chain, mesh refinement) is :mod:`trajopt.transcription.chain`
(``docs/DESIGN.md`` §4).
"""

from __future__ import annotations

import contextlib
import signal
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass, field, replace

import casadi as ca
import numpy as np

from surrogate.errors import require
from trajopt.defaults import DEFAULTS
from trajopt.model.contacts import stance_mask
from trajopt.transcription.initial_guess import cold_start
from trajopt.transcription.nlp import nlp_of
from trajopt.transcription.problem import TrajOptProblem
from trajopt.transcription.scaling import scaled_nlp, variable_scales
from trajopt.transcription.trajectory import Trajectory

SUCCESS = ("Solve_Succeeded", "Solved_To_Acceptable_Level")


@dataclass(frozen=True)
class SolveOptions:
    """IPOPT settings (exact Hessian, MUMPS)."""

    max_iter: int = DEFAULTS.plan_max_iter
    tol: float = 1e-6
    constr_viol_tol: float = 1e-8
    linear_solver: str = "mumps"
    mumps_pivot_order: int = 0
    """MUMPS fill-reducing ordering: 0 = AMD (IPOPT's default is 7, MUMPS's automatic choice); why AMD:
    DESIGN §6, measured in ``bench/NOTES.md`` §trajopt."""
    mumps_permuting_scaling: int = 0
    """MUMPS column permutation and scaling (MC64): 0 = off (IPOPT's default is 7, automatic)."""
    print_level: int = 0
    expand: bool = True
    """Expand the MX graph to SX before solving (much faster evaluation)."""
    ipopt: tuple[tuple[str, float | int | str], ...] = ()
    """Further IPOPT options as ``(name, value)`` pairs (for example ``("mu_init", 1e-4)``); they override
    the defaults above."""
    scale_variables: bool = False
    """Solve in ``y = x / s`` with the typical magnitudes of :mod:`trajopt.transcription.scaling`."""

    def __post_init__(self) -> None:
        require(self.max_iter >= 1, f"IPOPT max_iter must be >= 1, got {self.max_iter}")
        require(self.tol > 0 and self.constr_viol_tol > 0, "IPOPT tolerances must be > 0")
        for name in ("mumps_pivot_order", "mumps_permuting_scaling"):
            require(getattr(self, name) in range(8), f"{name} must be 0 … 7, got {getattr(self, name)}")


@dataclass(frozen=True)
class Duals:
    """IPOPT's multipliers of a solve: ``g`` of the constraint rows, ``x`` of the variable bounds."""

    g: np.ndarray
    x: np.ndarray


WARM_START_IPOPT = (
    ("warm_start_init_point", "yes"),
    ("mu_init", 1e-4),
    ("warm_start_bound_push", 1e-6),
    ("warm_start_slack_bound_push", 1e-6),
    ("warm_start_mult_bound_push", 1e-6),
)
"""IPOPT settings of a solve started from :class:`Duals` (DESIGN §4.2): IPOPT takes the start's
multipliers and moves it only 1e-6 inside its bounds, and its barrier parameter starts near a
converged solve's instead of at 0.1."""


@dataclass
class TrajOptResult:
    """One IPOPT solve: status, cost, timing, the trajectory and the raw variable blocks."""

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
    trajectory: Trajectory
    blocks: dict[str, np.ndarray] = field(default_factory=dict, repr=False)
    """Every variable block of the solution as its (column-major) matrix, for warm starts."""
    timings: dict = field(default_factory=dict)
    problem: TrajOptProblem | None = field(default=None, repr=False)
    duals: Duals | None = field(default=None, repr=False)

    @property
    def time_per_iteration(self) -> float:
        """Wall time per IPOPT iteration."""
        return self.wall_time / max(self.iterations, 1)


def trajectory_of(problem: TrajOptProblem, blocks: dict[str, np.ndarray]) -> Trajectory:
    """The :class:`Trajectory` of a solution's blocks (knot-major)."""
    robot, M = problem.robot, problem.knots
    contacts = robot.spec.contact_frames
    stance = np.array([stance_mask(contacts, problem.stance(k)) for k in range(M - 1)]).reshape(
        M - 1, len(contacts)
    )
    normals = np.tile(problem.normals[:1], (M - 1, len(contacts), 1)) if contacts else np.zeros((M - 1, 0, 3))
    rho_opt = blocks["rho"].ravel() if "rho" in blocks else np.full(M - 1, np.nan)
    return Trajectory(
        robot=robot.name, contacts=contacts, step=problem.task.step, q=blocks["q"].T, v=blocks["v"].T,
        tau=blocks["tau"].T, lam=blocks["lam"].T, stance=stance, normals=normals, mu=problem.mu,
        task=problem.task.name, objective=problem.objective, robot_spec=robot.spec.as_dict(),
        urdf_sha256=robot.urdf_sha256, results={"rho_opt": rho_opt},
    )  # fmt: skip


def _solver(problem: TrajOptProblem, options: SolveOptions, scales: np.ndarray,
            stop: ca.Callback) -> ca.Function:  # fmt: skip
    opts = {
        "iteration_callback": stop,
        "ipopt.max_iter": options.max_iter,
        "ipopt.tol": options.tol,
        "ipopt.constr_viol_tol": options.constr_viol_tol,
        "ipopt.linear_solver": options.linear_solver,
        **(
            {
                "ipopt.mumps_pivot_order": options.mumps_pivot_order,
                "ipopt.mumps_permuting_scaling": options.mumps_permuting_scaling,
            }
            if options.linear_solver == "mumps"
            else {}
        ),  # fmt: skip
        "ipopt.print_level": options.print_level,
        "ipopt.sb": "yes",
        "ipopt.hessian_approximation": "exact",
        "ipopt.mu_strategy": "adaptive",
        "print_time": False,
        "expand": options.expand,
        **{f"ipopt.{name}": value for name, value in options.ipopt},
    }
    nlp, extra = nlp_of(problem)
    if options.scale_variables:
        nlp, extra = scaled_nlp(nlp, extra, scales)
    return ca.nlpsol("trajopt", "ipopt", nlp, {**opts, **extra})


class _StopOnCtrlC(ca.Callback):
    """IPOPT's iteration callback: stop the solve (``User_Requested_Stop``) once Ctrl-C was pressed."""

    def __init__(self, nx: int, ng: int, seen: list):
        ca.Callback.__init__(self)
        self.nx, self.ng, self.seen = nx, ng, seen
        self.construct("stop_on_ctrl_c", {})

    def get_n_in(self):
        """Inputs: the outputs of ``nlpsol`` (CasADi's iteration-callback interface)."""
        return ca.nlpsol_n_out()

    def get_n_out(self):
        """One output: non-zero stops IPOPT."""
        return 1

    def get_name_in(self, i):
        """``nlpsol``'s output names."""
        return ca.nlpsol_out(i)

    def get_name_out(self, i):
        """The stop flag."""
        return "stop"

    def get_sparsity_in(self, i):
        """Dense ``x``, ``f``, ``g`` and multipliers; the parameters are empty."""
        name = ca.nlpsol_out(i)
        n = {"f": 1, "x": self.nx, "lam_x": self.nx, "g": self.ng, "lam_g": self.ng}.get(name)
        return ca.Sparsity.dense(n) if n is not None else ca.Sparsity(0, 0)

    def eval(self, arg):
        """1 (stop) once Ctrl-C was recorded."""
        return [1 if self.seen else 0]


@contextlib.contextmanager
def _ctrl_c_recorded(seen: list) -> Iterator[None]:
    """While IPOPT runs, Ctrl-C is recorded in ``seen`` instead of raised.

    Raised inside CasADi, ``KeyboardInterrupt`` is swallowed and IPOPT returns
    ``NonIpopt_Exception_Thrown`` (a "failed" plan, exit 3, and a CasADi warning); recorded,
    it stops IPOPT at its next iteration (:class:`_StopOnCtrlC`) and the caller re-raises it.
    Only the main thread with a Python SIGINT handler is wrapped.
    """
    main = threading.current_thread() is threading.main_thread()
    previous = signal.getsignal(signal.SIGINT) if main else None
    if not callable(previous):
        yield
        return
    signal.signal(signal.SIGINT, lambda signum, frame: seen.append(signum))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


def _run_solver(solver: ca.Function, seen: list, **inputs) -> dict:
    """``solver(**inputs)``; ``KeyboardInterrupt`` when Ctrl-C came during it, whatever IPOPT returned."""
    with _ctrl_c_recorded(seen):
        try:
            sol = solver(**inputs)
        except Exception:
            if seen:
                raise KeyboardInterrupt from None
            raise
    if seen:
        raise KeyboardInterrupt
    return sol


def solve(
    problem: TrajOptProblem,
    options: SolveOptions | None = None,
    x0: np.ndarray | None = None,
    duals: Duals | None = None,
) -> TrajOptResult:
    """Solve with IPOPT from ``x0`` (default: the quasi-static guess).

    ``duals``: start IPOPT's multipliers there too, with :data:`WARM_START_IPOPT` (before
    ``options.ipopt``, which overrides them).
    """
    options = options or SolveOptions()
    if duals is not None:
        require(
            duals.g.shape == (problem.g.shape[0],) and duals.x.shape == (problem.x.shape[0],),
            f"the multipliers' shapes {duals.g.shape}, {duals.x.shape} do not fit the problem's "
            f"{problem.g.shape[0]} rows and {problem.x.shape[0]} variables",
        )
        options = replace(options, ipopt=WARM_START_IPOPT + tuple(options.ipopt))
    start = time.perf_counter()
    compiled = problem.functions.compile() if problem.functions is not None else []
    compile_time = time.perf_counter() - start
    s = variable_scales(problem) if options.scale_variables else np.ones(problem.x.shape[0])
    seen: list = []  # Ctrl-C during the solve (see _ctrl_c_recorded)
    stop = _StopOnCtrlC(problem.x.shape[0], problem.g.shape[0], seen)
    solver = _solver(problem, options, s, stop)
    setup = time.perf_counter() - start + problem.build_time
    x0 = cold_start(problem) if x0 is None else x0
    start = time.perf_counter()
    start_duals = {} if duals is None else {"lam_g0": duals.g, "lam_x0": duals.x * s}
    sol = _run_solver(solver, seen, x0=x0 / s, lbx=problem.lbx / s, ubx=problem.ubx / s, lbg=problem.lbg,
                      ubg=problem.ubg, **start_duals)  # fmt: skip
    wall = time.perf_counter() - start
    stats = solver.stats()
    x = s * np.array(sol["x"]).ravel()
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
    blocks = {name: problem.unpack(x, name) for name in problem.layout}
    timings = {k: v for k, v in stats.items() if k.startswith("t_wall_") or k.startswith("n_call_")}
    timings["compile"], timings["compiled"] = compile_time, compiled
    return TrajOptResult(
        task=problem.task.name, objective=problem.objective, status=stats["return_status"],
        success=stats["return_status"] in SUCCESS, iterations=int(stats["iter_count"]), wall_time=wall,
        setup_time=setup, cost=float(sol["f"]), max_violation=float(viol.max(initial=0.0)),
        worst_constraints=[w for w in worst if w[1] > 0], x=x, trajectory=trajectory_of(problem, blocks),
        blocks=blocks, timings=timings, problem=problem,
        duals=Duals(np.array(sol["lam_g"]).ravel(), np.array(sol["lam_x"]).ravel() / s),
    )  # fmt: skip
