"""The best-force SUF of a configuration: the affine SUF maximised over the contact forces too.

``ρ_best(q) = max_{λ, K̄_λ, ρ} ρ`` subject to static equilibrium of ``λ`` and §3.1 at the
state ``(q, τ(λ), λ)``, where ``τ(λ) = g_j(q) − J_s,jᵀλ`` (inverse dynamics, ``v = v̇ = 0``).
For a fixed ``q`` every constraint is jointly convex in ``(λ, K̄_λ, ρ)`` (DESIGN §3.5):

* base balance ``J_s,bᵀλ = g_b(q)`` and the recourse's ``J_s,bᵀK̄_λ + ρJ_e,bᵀ = 0`` are linear;
* a torque row ``‖K̄_τ[i]‖ ≤ τ_max,i ∓ τ_i(λ)`` is a second-order cone whose norm side is
  linear in ``(K̄_λ, ρ)`` and whose bound is affine in ``λ``;
* a side face ``‖aᵀK̄_λ,c‖ ≤ −a·λ_c`` is a second-order cone in ``(K̄_λ, λ)`` (and implies
  ``a·λ_c ≤ 0``; the four side faces imply the unilateral row).

So ``ρ_best`` is one SOCP, solved here with Clarabel. With ``λ`` fixed at the minimum-norm
forces it is the ordinary affine SUF, so ``ρ_best`` is never below it. The true SUF needs no
such analogue: ρ* of a static configuration does not depend on ``λ`` (DESIGN §3.5), so
``ρ_best ≤ ρ*(q)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import clarabel
import numpy as np
import scipy.sparse as sp

from surrogate.errors import InvalidState
from trajopt.model.conic import CONVERGED, PatternSolver, solve_conic
from trajopt.model.friction import contact_pyramids
from trajopt.model.kinematics import inverse_dynamics, stance_jacobians
from trajopt.model.robots import Robot
from trajopt.model.state import StanceState, make_state
from trajopt.suf.certify import RETRY_STATUSES, careful_suf_settings, classify, constraint_violation
from trajopt.suf.validity import torque_slack


@dataclass(frozen=True)
class BestForceResult:
    """``ρ_best`` [N], its status, and the state with the forces that achieve it."""

    rho: float
    status: str
    state: StanceState | None
    """The configuration with the optimal ``λ`` and its torques ``τ(λ)`` (None unless solved)."""
    K_lambda_bar: np.ndarray | None = None

    @property
    def ok(self) -> bool:
        """True when ``rho`` is a certified value (``solved``, or ``almost_solved`` within its tolerance)."""
        return self.status in CONVERGED


def certified_status(robot: Robot, sol, g, J_s, J_e, P, lam, tau, K) -> str:
    """The affine solver's status rule (:func:`~trajopt.suf.affine.classify`) for a best-force solve.

    Recomputed from the data: the §3.1 constraints at ``(q, τ(λ), λ)`` with the solution's gains,
    base balance of ``λ`` (relative to the gravity wrench), and the duality gap.
    """
    nb, rho = robot.n_base, float(sol.x[0])
    violation = constraint_violation(J_s, J_e, P, torque_slack(robot, tau), lam, rho, K, nb)
    if nb:
        balance = np.abs(J_s[:, :nb].T @ lam - g[:nb]).max() / (1.0 + np.abs(g[:nb]).max())
        violation = max(violation, float(balance))
    return classify(sol.status, violation, abs(sol.objective - sol.dual_objective), sol.objective)


def _assemble(robot: Robot, nc: int, g, J_s, J_e, P) -> tuple[np.ndarray, np.ndarray, list]:
    """Dense ``A``, ``b`` and the cones of the SOCP in ``x = [ρ, vec(K̄_λ) column-major, λ]``."""
    nb, nj, m = robot.n_base, robot.nj, 3 * nc
    n = 1 + 3 * m + m

    def k_col(j: int) -> slice:
        return slice(1 + j * m, 1 + (j + 1) * m)

    lam_cols = slice(1 + 3 * m, n)
    rows, rhs, cones = [], [], []

    def add(block: np.ndarray, b: np.ndarray) -> None:
        rows.append(block)
        rhs.append(b)

    # zero cone: recourse base balance (3 nb), then equilibrium (nb)
    if nb:
        for j in range(3):
            block = np.zeros((nb, n))
            block[:, 0], block[:, k_col(j)] = J_e[j, :nb], J_s[:, :nb].T
            add(block, np.zeros(nb))
        block = np.zeros((nb, n))
        block[:, lam_cols] = J_s[:, :nb].T
        add(block, g[:nb])
        cones.append(clarabel.ZeroConeT(4 * nb))
    block = np.zeros((1, n))  # ρ ≥ 0
    block[0, 0] = -1.0
    add(block, np.zeros(1))
    cones.append(clarabel.NonnegativeConeT(1))
    for i in range(nj):  # (τ_max ∓ τ_i(λ), K̄_τ[i, :]) with K̄_τ = −(J_s,jᵀK̄ + ρ J_e,jᵀ)
        col = nb + i
        for sign in (1.0, -1.0):
            block = np.zeros((4, n))
            block[0, lam_cols] = -sign * J_s[:, col]  # s_0 = τ_max − sign·(g_i − J_s[:, i]·λ)
            for j in range(3):
                block[1 + j, 0], block[1 + j, k_col(j)] = J_e[j, col], J_s[:, col]
            add(block, np.r_[robot.tau_max[i] - sign * g[col], np.zeros(3)])
            cones.append(clarabel.SecondOrderConeT(4))
    for c in range(nc):
        for a in P[c][:4]:  # (−a·λ_c, aᵀK̄_λ,c)
            block = np.zeros((4, n))
            block[0, 1 + 3 * m + 3 * c : 1 + 3 * m + 3 * c + 3] = a
            for j in range(3):
                start = 1 + j * m + 3 * c
                block[1 + j, start : start + 3] = -a
            add(block, np.zeros(4))
            cones.append(clarabel.SecondOrderConeT(4))
    return np.vstack(rows), np.concatenate(rhs), cones


PATTERN_TOL = 1e-9
"""Largest total magnitude of ``A`` entries outside the structural pattern that counts as rounding noise."""


def _generic_configuration(robot: Robot, rng: np.random.Generator) -> np.ndarray:
    """A random configuration: joints uniform in their limits (±π if unbounded), a random base rotation."""
    nb = 7 if robot.spec.floating_base else 0
    lo = np.maximum(robot.model.lowerPositionLimit[nb:], -np.pi)
    hi = np.minimum(robot.model.upperPositionLimit[nb:], np.pi)
    q = robot.q_nominal.copy()
    q[nb:] = rng.uniform(lo, hi)
    if nb:
        quat = rng.normal(size=4)
        q[3:7] = quat / np.linalg.norm(quat)
    return q


class BestForceSolver:
    """ρ_best of many configurations with one contact set: the SOCP set up once, then updated.

    The sparsity pattern of ``A`` is structural (computed once from the Jacobians' nonzeros
    at two random configurations, with dense gravity and pyramids; a solve with an entry
    outside it raises), so each :meth:`solve` only writes the new values into a kept
    Clarabel solver (:class:`~trajopt.model.conic.PatternSolver`). A solve that stops with a
    retry status is solved again from scratch with the careful settings, as the affine solver
    does.
    """

    def __init__(self, robot: Robot, contacts: tuple[str, ...] | None = None, frame: str | None = None):
        self.robot = robot
        self.contacts = tuple(robot.spec.contact_frames if contacts is None else contacts)
        if not self.contacts and robot.spec.floating_base:
            raise InvalidState("a floating-base robot with no contact cannot stand still")
        self.frame = frame or robot.spec.ee_frame
        self._data = robot.model.createData()
        nc, nv = len(self.contacts), robot.model.nv
        generic = np.zeros((3 * nc + 3, nv), bool)  # the Jacobians' structural nonzeros: two random poses
        rng = np.random.default_rng(0)
        for _ in range(2):
            q = _generic_configuration(robot, rng)
            jac = stance_jacobians(robot, self._data, q, self.contacts, self.frame)
            generic |= np.abs(np.vstack([jac.J_s, jac.J_e])) > 1e-12
        ones_A, _, cones = _assemble(robot, nc, np.ones(nv), generic[: 3 * nc].astype(float),
                                     generic[3 * nc :].astype(float), np.ones((nc, 5, 3)))  # fmt: skip
        pattern = sp.csc_matrix(ones_A != 0)
        pattern.sort_indices()
        self._rows, self._cols = (
            pattern.indices,
            np.repeat(np.arange(pattern.shape[1]), np.diff(pattern.indptr)),
        )
        cost = np.zeros(pattern.shape[1])
        cost[0] = -1.0
        self._cost, self._cones, self._shape = cost, cones, pattern.shape
        self._solver = PatternSolver(pattern.shape, pattern.indices, pattern.indptr, cost, cones)

    def reset(self) -> None:
        """The next solve starts a fresh Clarabel solver (bit-equal repeats from here on)."""
        self._solver.reset()

    def solve(self, q, mu: float | None = None, normals=None) -> BestForceResult:
        """``ρ_best(q)`` with the solver's contacts (``mu``, ``normals`` as :func:`make_state`)."""
        robot, nc = self.robot, len(self.contacts)
        blank = make_state(robot, q, np.zeros(robot.nj), np.zeros(3 * nc), self.contacts, mu, normals)
        nv, nb, m = robot.model.nv, robot.n_base, 3 * nc
        zeros = np.zeros(nv)
        g = inverse_dynamics(robot, self._data, blank.q, zeros, zeros, np.zeros((0, nv)), np.zeros(0))
        jac = stance_jacobians(robot, self._data, blank.q, blank.contacts, self.frame)
        P = contact_pyramids(blank.q, robot.spec.floating_base, blank.normals, blank.mu)
        A, b, _ = _assemble(robot, nc, g, jac.J_s, jac.J_e, P)
        values = A[self._rows, self._cols]
        if np.abs(A).sum() - np.abs(values).sum() > PATTERN_TOL:  # rounding noise (1e-17) is dropped
            raise InvalidState("the SOCP has entries outside its structural pattern (a non-tree Jacobian?)")
        sol = self._solver.solve(values, b)
        if str(sol.status) in RETRY_STATUSES:  # as the affine solver: once more with careful settings
            n = self._shape[1]
            sol = solve_conic(sp.csc_matrix((n, n)), self._cost, sp.csc_matrix(A), b, self._cones,
                              careful_suf_settings())  # fmt: skip
        if not sol.converged:
            return BestForceResult(float("nan"), str(sol.status), None)
        lam = sol.x[1 + 3 * m :]
        tau = g[nb:] - jac.J_s[:, nb:].T @ lam
        K = sol.x[1 : 1 + 3 * m].reshape(3, m).T
        status = certified_status(robot, sol, g, jac.J_s, jac.J_e, P, lam, tau, K)
        if status not in CONVERGED:
            return BestForceResult(float("nan"), status, None)
        state = make_state(robot, blank.q, tau, lam, blank.contacts, blank.mu, blank.normals)
        return BestForceResult(float(sol.x[0]), status, state, K)


def best_force_suf(robot: Robot, q, contacts: tuple[str, ...] | None = None, mu: float | None = None,
                   normals=None, frame: str | None = None) -> BestForceResult:  # fmt: skip
    """``ρ_best(q)``: the largest affine SUF over contact forces that hold ``q`` still (one solve)."""
    return BestForceSolver(robot, contacts, frame).solve(q, mu, normals)
