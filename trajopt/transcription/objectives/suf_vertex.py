"""``suf-vertex``: maximise the vertex-rule bound of ρ* at every knot (``docs/DESIGN.md`` §3.4, §4).

Per knot, ``ρ_k`` and one recourse ``Δλ_j`` per vertex of a geodesic polytope are NLP
variables; ``ρ_k v_j ∈ F`` for every vertex makes ``ρ_k ≤ ρ*`` certified at the solution.
Warm-started from the affine SUF of the previous trajectory: ``ρ = ρ_aff/R`` and
``Δλ_j = K̄_λ v_j / R`` is feasible (``‖v_j‖ = R``).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from surrogate.errors import InvalidTask
from trajopt.model.contacts import stance_rows
from trajopt.suf.affine import SufBatchSolver
from trajopt.suf.vertex import DIRECTION_COUNTS, geodesic_polytope
from trajopt.transcription.constraints.contacts import contact_constants
from trajopt.transcription.constraints.vertex import vertex_constraints
from trajopt.transcription.knots.function import stacked
from trajopt.transcription.objectives.base import TORQUE_REGULARISER, Objective, torque_cost

RECOURSE_REGULARISER = 1e-4
"""Weight of ``Σ‖Δλ_j‖²/(N(M−1))``: makes each knot's recourse unique (the LP optimum is not);
the weights tried: ``bench/NOTES.md`` §compare-true."""

DEFAULT_DIRECTIONS = 12
"""Vertices of the default polytope (the icosahedron, R/r 1.258); see ``bench/NOTES.md`` §compare-true."""


def directions_of(options: dict) -> int:
    """The polytope's vertex count from an objective's options; a clear error otherwise."""
    n = options.get("directions", DEFAULT_DIRECTIONS)
    if n not in DIRECTION_COUNTS:
        raise InvalidTask(f"suf-vertex directions must be one of {tuple(DIRECTION_COUNTS)}, got {n}")
    return int(n)


def recourse_rows(all_contacts: tuple[str, ...], stance: tuple[str, ...], directions: int) -> list[int]:
    """Rows of the recourse block (direction-major, 3 n_c per direction) that belong to ``stance``."""
    m, feet = 3 * len(all_contacts), stance_rows(all_contacts, stance)
    return [j * m + r for j in range(directions) for r in feet]


class SufVertex(Objective):
    """Maximise ``Σ ρ_k/(M−1)`` subject to the vertex rule at every knot, plus the torque regulariser."""

    name = "suf-vertex"
    chain = ("feasible", "torque", "suf-exact")
    summary = "maximise the vertex-rule bound of the true SUF ρ* at every knot (--directions N)"
    option_names = ("directions",)

    def declare(self, c):
        """``rho`` (1 × M−1) and ``recourse`` (3 n_c N × M−1)."""
        M, nc, N = c.task.knots, len(c.robot.spec.contact_frames), directions_of(c.options)
        c.extra["rho"] = c.b.variable("rho", 1, M - 1)
        c.extra["recourse"] = c.b.variable("recourse", 3 * nc * N, M - 1)

    def constrain_interval(self, c, stance, ks, lam, normals):
        """Base balance, torque limits and pyramids of every vertex force at the knots ``ks`` (one block)."""
        robot, N = c.robot, directions_of(c.options)
        vertices = geodesic_polytope(DIRECTION_COUNTS[N]).vertices
        parts = {"stance": stance, "frame": robot.spec.ee_frame, "vertices": vertices}
        fn = c.functions.get("vertex", parts, lambda: stacked(vertex_constraints(
            c.sym, stance, None, None, robot.spec.ee_frame, vertices)), constants=2)  # fmt: skip
        D = c.extra["recourse"][recourse_rows(robot.spec.contact_frames, stance, N), :][:, ks]
        n_base, n_torque = robot.n_base * N, robot.nj * N
        n_friction = fn.n_out - n_base - n_torque
        tau_max = np.tile(robot.tau_max, N)
        lb = np.r_[np.zeros(n_base), -tau_max, np.full(n_friction, -np.inf)]
        ub = np.r_[np.zeros(n_base), tau_max, np.zeros(n_friction)]
        args = (c.Q[:, ks], c.T[:, ks], lam, c.extra["rho"][:, ks], D)
        c.b.constrain_mapped("vertex", fn, args, np.tile(lb, len(ks)), np.tile(ub, len(ks)), knots=ks,
                             constants=contact_constants(normals, c.mu))  # fmt: skip

    def cost(self, c):
        """``−Σ ρ_k/(M−1)`` plus the torque and recourse regularisers."""
        M, N = c.task.knots, directions_of(c.options)
        recourse = RECOURSE_REGULARISER * ca.sumsqr(c.extra["recourse"]) / (N * (M - 1))
        return -ca.sum2(c.extra["rho"]) / (M - 1) + TORQUE_REGULARISER * torque_cost(c) + recourse, {}

    def set_bounds(self, p):
        """``ρ ≥ 0``; the recourse of swing feet is 0."""
        contacts, M, N = p.robot.spec.contact_frames, p.knots, directions_of(p.options)
        shape = (3 * len(contacts) * N, M - 1)
        lo, hi = np.full(shape, -np.inf), np.full(shape, np.inf)
        for k in range(M - 1):
            swing = tuple(c for c in contacts if c not in p.stance(k))
            lo[recourse_rows(contacts, swing, N), k] = hi[recourse_rows(contacts, swing, N), k] = 0.0
        p.pack(p.lbx, "rho", np.zeros((1, M - 1)))
        p.pack(p.lbx, "recourse", lo)
        p.pack(p.ubx, "recourse", hi)

    def warm_start(self, problem, previous, x0):
        """The affine SUF of the previous trajectory, scaled onto the polytope (0 where invalid)."""
        robot, M, N = problem.robot, problem.knots, directions_of(problem.options)
        contacts = robot.spec.contact_frames
        poly = geodesic_polytope(DIRECTION_COUNTS[N])
        solver = SufBatchSolver(robot)
        rho, D = np.zeros(M - 1), np.zeros((3 * len(contacts) * N, M - 1))
        for k in range(M - 1):
            res = solver.solve(previous.trajectory.state(robot, k), explain=False)
            if res.ok:
                Kbar = np.zeros((3 * len(contacts), 3))
                Kbar[stance_rows(contacts, problem.stance(k))] = res.K_lambda_bar
                rho[k] = res.rho / poly.circumradius
                D[:, k] = (Kbar @ poly.vertices.T / poly.circumradius).ravel(order="F")
        x0 = x0.copy()
        problem.pack(x0, "rho", rho[None, :])
        problem.pack(x0, "recourse", D)
        return x0


OBJECTIVE = SufVertex()
