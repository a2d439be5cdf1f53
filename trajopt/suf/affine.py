"""The exact affine SUF of a state (DESIGN §3.1), its limb-lock analysis and the closed form.

``affine_suf`` solves one state; :class:`SufBatchSolver` labels many states and keeps one
Clarabel solver per program structure (contact set, limb lock), updating only its numbers.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from surrogate.errors import InvalidConfig
from trajopt.model.conic import CONVERGED, ConicSolution, PatternSolver, solve_conic
from trajopt.model.kinematics import stance_jacobians
from trajopt.model.robots import Robot
from trajopt.model.state import StanceState, make_state
from trajopt.suf.certify import (
    RETRY_STATUSES,
    careful_suf_settings,
    classify,
    constraint_violation,
    suf_settings,
)
from trajopt.suf.program import (
    CompiledSuf,
    SufStructure,
    assemble_rhs,
    compile_structure,
    face_margins,
    make_structure,
)
from trajopt.suf.validity import clipped_margins, state_pyramids, state_violations, torque_slack

PIN_TOL = 1e-5
"""A cone whose margin (N·m of torque slack, N of face margin) is at most this is written as
the equality it implies (``K̄_τ[i, :] = 0``, ``aᵀK̄_λ,c = 0``, or ``K̄_λ,c = 0`` for an
unloaded foot). This can only shrink the feasible set, so ``ρ`` stays a certified lower
bound; it is lower than the exact value by at most the margin times the constraint's dual."""


@dataclass(frozen=True)
class Binding:
    """An active constraint at the optimum and the sensitivity ``dρ/d(margin)`` (its dual)."""

    name: str
    kind: str
    sensitivity: float


@dataclass(frozen=True)
class ProgramPoint:
    """A solved program: its compiled structure, primal ``x`` and dual ``z`` (Clarabel's convention)."""

    compiled: CompiledSuf
    x: np.ndarray
    z: np.ndarray


@dataclass(frozen=True)
class AffineSufResult:
    """Solution of the affine-SUF SOCP at one state.

    ``status`` is ``solved`` / ``almost_solved`` when ``rho`` is valid, ``invalid_state``
    when the state already violates a limit or pyramid (see ``violations``),
    ``uncertified`` when the solver converged but its answer violates the constraints
    recomputed from the data (:func:`~trajopt.suf.certify.constraint_violation`), or the solver's failure
    (``infeasible``, ``unbounded``, ``max_iterations``, ...). ``rho`` is
    NaN whenever the status is not a converged one. Gains ``K = K̄ / ρ`` map a force
    ``f`` (for a shaped ball, the unit direction scaled by ``ρ``) to ``Δλ = K_λ f``,
    ``Δτ = K_τ f``; they are NaN when ``ρ = 0``.
    """

    rho: float
    status: str
    K_lambda: np.ndarray
    K_tau: np.ndarray
    K_lambda_bar: np.ndarray
    K_tau_bar: np.ndarray
    iterations: int
    primal_residual: float
    dual_residual: float
    solve_time: float
    """Seconds inside Clarabel."""
    wall_time: float
    """Seconds of the whole evaluation: kinematics, assembly and solve."""
    contacts: tuple[str, ...]
    frame: str
    binding: tuple[Binding, ...] = ()
    violations: tuple[str, ...] = ()
    attempts: int = 1
    """2 when the first solve failed numerically and the careful retry produced this result."""
    solver_status: str = ""
    """Clarabel's own status; ``status`` adds the checks of :func:`~trajopt.suf.certify.classify`."""
    duality_gap: float = float("nan")
    """[N] Primal minus dual objective: the optimum is at most this above ``rho``."""
    point: ProgramPoint | None = None
    """The program's structure, primal ``x`` and dual ``z`` (kept on request, for sensitivities)."""

    @property
    def ok(self) -> bool:
        """True when ``rho`` is a converged SUF value."""
        return self.status in CONVERGED


def _invalid(state: StanceState, frame: str, violations: tuple[str, ...], nj: int) -> AffineSufResult:
    nan_l, nan_t = np.full((3 * len(state.contacts), 3), np.nan), np.full((nj, 3), np.nan)
    return AffineSufResult(np.nan, "invalid_state", nan_l, nan_t, nan_l, nan_t, 0, np.nan, np.nan, 0.0, 0.0,
                           state.contacts, frame, (), violations)  # fmt: skip


def _binding(s: SufStructure, sol: ConicSolution, b: np.ndarray) -> tuple[Binding, ...]:
    """Active torque/friction constraints, ranked by their dual ``dρ/d(margin)``."""
    lin = s.n_zero + 1 + np.arange(len(s.linear_joints))
    first = s.n_zero + s.n_nonneg + 4 * np.arange(s.n_soc)
    soc_margin = sol.s[first] - np.linalg.norm(sol.s[first[:, None] + np.arange(1, 4)], axis=1)
    margin = np.concatenate([sol.s[lin], soc_margin])
    dual = np.concatenate([sol.z[lin], sol.z[first]])
    scale = np.maximum(1.0, np.abs(np.concatenate([b[lin], b[first]])))
    names = [f"torque {s.joint_names[i]}" for i in s.linear_joints] + list(s.soc_names)
    active = (margin <= 1e-6 * scale) & (dual > 1e-7)
    return tuple(
        Binding(names[i], names[i].split()[0], float(dual[i])) for i in np.argsort(-dual) if active[i]
    )


def _solve_with_retry(compiled: CompiledSuf, solver: PatternSolver, A_data: np.ndarray, b: np.ndarray
                      ) -> tuple[ConicSolution, int]:  # fmt: skip
    """The program's solution and the attempts it took: a numerical failure is solved again, carefully."""
    sol = solver.solve(A_data, b)
    if sol.status not in RETRY_STATUSES:
        return sol, 1
    s = compiled.structure
    A = sp.csc_matrix((A_data, compiled.rows, compiled.indptr), shape=compiled.shape)
    P = sp.csc_matrix((compiled.shape[1], compiled.shape[1]))
    return solve_conic(P, s.objective(), A, b, s.cones(), careful_suf_settings()), 2


class SufBatchSolver:
    """Affine SUF of many states of one robot at one frame, reusing solver set-ups.

    ``frame`` defaults to the EE (DESIGN §3.3: any frame). ``shape`` is the 3×3 matrix ``E``
    of a directional ellipsoid ``{E u : ‖u‖ ≤ ρ}`` (default: the ball).
    """

    def __init__(
        self, robot: Robot, frame: str | None = None, shape: np.ndarray | None = None, settings=None
    ):
        self.robot = robot
        self._settings = settings or suf_settings()
        self.frame = frame or robot.spec.ee_frame
        if robot.model.frames[robot.frame_id(self.frame)].parentJoint == 0:
            raise InvalidConfig(
                f"frame {self.frame!r} is fixed to the world: no joint moves it, so a force there never "
                "reaches the robot and its SUF is unbounded; choose a frame of the robot"
            )
        self._shape_T = None if shape is None else np.asarray(shape, float).T
        self._data = robot.model.createData()
        self._templates: dict[tuple, tuple[CompiledSuf, PatternSolver]] = {}

    def _template(self, contacts, locked_contacts, locked_joints, pinned_faces):
        key = (contacts, locked_contacts, locked_joints, pinned_faces)
        if key not in self._templates:
            robot = self.robot
            limbs = [robot.limb_joints(c) for c in contacts]
            frame_limb = robot.limb_joints(self.frame)
            s = make_structure(
                robot.n_base, contacts, robot.actuated_joint_names, limbs, frame_limb,
                locked_contacts, locked_joints, pinned_faces,
            )  # fmt: skip
            compiled = compile_structure(s, limbs, frame_limb)
            solver = PatternSolver(
                compiled.shape, compiled.rows, compiled.indptr, s.objective(), s.cones(), self._settings
            )
            self._templates[key] = (compiled, solver)
        return self._templates[key]

    def _fixed_rows(self, state: StanceState, locked, slack, margins):
        """Rows fixed to zero: the limb lock, plus cones with no margin (``PIN_TOL``)."""
        robot = self.robot
        for name in locked:
            if name not in state.contacts:
                raise InvalidConfig(f"cannot lock {name!r}: not in contact {state.contacts}")
        unloaded = {c for c in range(len(state.contacts)) if margins[c, 4] <= PIN_TOL}
        contacts = tuple(sorted(unloaded | {state.contacts.index(n) for n in locked}))
        joints = {i for name in locked for i in robot.limb_joints(name)}
        joints |= {int(i) for i in np.flatnonzero(slack <= PIN_TOL)}
        faces = tuple((int(c), int(k)) for c, k in zip(*np.nonzero(margins[:, :4] <= PIN_TOL)))
        return contacts, tuple(sorted(joints)), faces

    def assemble(self, state: StanceState, compiled: CompiledSuf) -> tuple[np.ndarray, np.ndarray]:
        """CSC values of ``A`` and the vector ``b`` of a program of structure ``compiled`` at ``state``."""
        pyramids = state_pyramids(self.robot, state)
        margins = clipped_margins(state, face_margins(pyramids, state.lam))
        slack = torque_slack(self.robot, state.tau)
        jac = stance_jacobians(self.robot, self._data, state.q, state.contacts, self.frame)
        J_e = jac.J_e if self._shape_T is None else self._shape_T @ jac.J_e
        return compiled.matrix_data(jac.J_s, J_e, pyramids), assemble_rhs(compiled.structure, slack, margins)

    def solve(
        self, state: StanceState, locked: tuple[str, ...] = (), explain: bool = True, keep_point: bool = False
    ) -> AffineSufResult:
        """SUF of one validated state.

        ``locked`` names contacts whose limb is locked; ``explain`` also ranks the binding
        constraints (skip it when labelling many states); ``keep_point`` keeps the program's
        primal and dual solution in ``point`` (:mod:`trajopt.suf.sensitivity`).
        """
        start = time.perf_counter()
        robot = self.robot
        pyramids = state_pyramids(robot, state)
        margins = face_margins(pyramids, state.lam)
        violations = state_violations(robot, state, margins)
        if violations:
            return _invalid(state, self.frame, violations, robot.nj)
        margins = clipped_margins(state, margins)  # within the tolerance: on the boundary
        slack = torque_slack(robot, state.tau)
        fixed = self._fixed_rows(state, tuple(locked), slack, margins)
        compiled, solver = self._template(state.contacts, *fixed)
        s = compiled.structure
        jac = stance_jacobians(robot, self._data, state.q, state.contacts, self.frame)
        J_e = jac.J_e if self._shape_T is None else self._shape_T @ jac.J_e
        b = assemble_rhs(s, slack, margins)
        A_data = compiled.matrix_data(jac.J_s, J_e, pyramids)
        sol, attempts = _solve_with_retry(compiled, solver, A_data, b)
        rho = float(sol.x[0]) if sol.converged else np.nan
        K_lambda_bar = sol.x[1:].reshape(3, 3 * s.n_contacts).T
        violation = np.nan
        if sol.converged:
            violation = constraint_violation(
                jac.J_s, J_e, pyramids, slack, state.lam, rho, K_lambda_bar, robot.n_base
            )
        gap = abs(sol.objective - sol.dual_objective)
        status = classify(sol.status, violation, gap, sol.objective)
        if status == "uncertified":
            rho = np.nan
        Jsj, Jej = jac.J_s[:, robot.n_base :], J_e[:, robot.n_base :]
        K_tau_bar = -(Jsj.T @ K_lambda_bar + rho * Jej.T)
        scale = 1.0 / rho if rho > 0 else np.nan
        return AffineSufResult(
            rho=rho, status=status, K_lambda=K_lambda_bar * scale, K_tau=K_tau_bar * scale,
            K_lambda_bar=K_lambda_bar, K_tau_bar=K_tau_bar, iterations=sol.iterations,
            primal_residual=sol.primal_residual, dual_residual=sol.dual_residual, solve_time=sol.solve_time,
            wall_time=time.perf_counter() - start, contacts=state.contacts, frame=self.frame,
            binding=_binding(s, sol, b) if status in CONVERGED and explain else (), attempts=attempts,
            solver_status=sol.status, duality_gap=gap if sol.converged else np.nan,
            point=ProgramPoint(compiled, np.array(sol.x), np.array(sol.z)) if keep_point else None,
        )  # fmt: skip

    def solve_many(
        self, states, locked: tuple[str, ...] = (), progress: bool = False, explain: bool = False
    ) -> list[AffineSufResult]:
        """SUF of each state, in order (without binding constraints unless ``explain``)."""
        if progress:
            from tqdm import tqdm

            states = tqdm(states, desc="SUF", unit="state")
        return [self.solve(state, locked, explain) for state in states]


def affine_suf(
    robot: Robot,
    q,
    tau,
    lam=None,
    contacts: tuple[str, ...] | None = None,
    mu: float | None = None,
    normals=None,
    frame: str | None = None,
    shape: np.ndarray | None = None,
    locked: tuple[str, ...] = (),
) -> AffineSufResult:
    """Affine SUF (DESIGN §3.1) of the state ``(q, τ, λ)``.

    ``contacts`` defaults to every contact frame of the spec, ``mu`` to the spec's friction,
    ``normals`` to flat ground. Raises :class:`~surrogate.errors.InvalidState` for wrong shapes
    or NaN; a state that violates a limit or pyramid returns ``status='invalid_state'``.
    """
    state = make_state(robot, q, tau, lam, contacts, mu, normals)
    return SufBatchSolver(robot, frame, shape).solve(state, locked)


def fixed_base_closed_form(robot: Robot, q, tau, frame: str | None = None) -> float:
    """``ρ = min_i slack_i / ‖J_e[:, i]‖`` for a fixed-base robot (DESIGN §3.1)."""
    if robot.spec.floating_base:
        raise InvalidConfig("the closed form holds for fixed-base robots only")
    data = robot.model.createData()
    J_e = stance_jacobians(robot, data, np.asarray(q, float), (), frame or robot.spec.ee_frame).J_e
    norms = np.linalg.norm(J_e, axis=0)
    slack = robot.tau_max - np.abs(np.asarray(tau, float))
    with np.errstate(divide="ignore"):
        ratio = np.where(norms > 0, slack / np.where(norms > 0, norms, 1.0), np.inf)
    return float(ratio.min())
