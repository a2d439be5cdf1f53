"""``suf-exact``: the exact bilevel formulation, ``ρ_k, K̄_λ,k`` and §3.1 at every knot (DESIGN §4)."""

from __future__ import annotations

import casadi as ca
import numpy as np

from surrogate.errors import InvalidTask
from trajopt.model.contacts import stance_rows
from trajopt.suf.affine import SufBatchSolver
from trajopt.transcription.constraints.contacts import contact_constants
from trajopt.transcription.constraints.suf import CONE_FORMS, suf_constraints
from trajopt.transcription.objectives.base import (
    TORQUE_REGULARISER,
    Objective,
    motion_cost,
    motion_weight_of,
    torque_cost,
)


def k_rows(all_contacts: tuple[str, ...], stance: tuple[str, ...]) -> list[int]:
    """Rows of ``vec(K̄_λ)`` (3 n_c × 3, column-major) that belong to the stance feet."""
    m, feet = 3 * len(all_contacts), stance_rows(all_contacts, stance)
    return [j * m + r for j in range(3) for r in feet]


DEFAULT_CONE_FORM = "norm"
"""How the §3.1 cones enter the NLP unless ``cone_form`` says otherwise (``docs/DESIGN.md`` §4.2):
the smoothed norm, convex in the gains and slacks, took fewer iterations than the squared form
at 41 and 81 knots on both tasks of ``bench/levers-*.md`` once combined with the motion term."""

DEFAULT_MOTION_WEIGHT = 1e-2
"""Weight of :func:`~trajopt.transcription.objectives.base.motion_cost` unless ``motion_weight``
says otherwise: on a plateau of ρ it picks the plan that moves least (``docs/DESIGN.md`` §4.2)."""


def cone_form_of(options: dict) -> str:
    """The ``cone_form`` option (one of ``CONE_FORMS``)."""
    form = options.get("cone_form", DEFAULT_CONE_FORM)
    if form not in CONE_FORMS:
        raise InvalidTask(f"suf-exact cone form must be one of {CONE_FORMS}, got {form!r}")
    return form


class SufExact(Objective):
    """Maximise ``Σ ρ_k/(M−1)`` subject to the affine-SUF constraints, plus the torque regulariser."""

    name = "suf-exact"
    chain = ("feasible", "torque")
    summary = "maximise the exact affine SUF at every knot (the bilevel formulation)"
    option_names = ("cone_form", "motion_weight")

    def declare(self, c):
        """``rho`` (1 × M−1) and ``K`` (9 n_c × M−1)."""
        M, nc = c.task.knots, len(c.robot.spec.contact_frames)
        c.extra["rho"] = c.b.variable("rho", 1, M - 1)
        c.extra["K"] = c.b.variable("K", 9 * nc, M - 1)

    def constrain_interval(self, c, stance, ks, lam, normals):
        """§3.1 at the knots ``ks``, its cones in the ``cone_form`` option's form."""
        robot, form = c.robot, cone_form_of(c.options)
        parts = {"stance": stance, "frame": robot.spec.ee_frame, "form": form}
        build = lambda: suf_constraints(c.sym, stance, None, None, robot.spec.ee_frame, form)  # noqa: E731
        suf = c.functions.get("suf", parts, build, constants=2)
        n_base_rows, n_rows = 3 * robot.n_base, suf.n_out
        lb = np.r_[np.zeros(n_base_rows), np.full(n_rows - n_base_rows, -np.inf)]
        K = c.extra["K"][k_rows(robot.spec.contact_frames, stance), :][:, ks]
        args = (c.Q[:, ks], c.T[:, ks], lam, c.extra["rho"][:, ks], K)
        c.b.constrain_mapped("suf", suf, args, np.tile(lb, len(ks)), np.zeros(n_rows * len(ks)), knots=ks,
                             constants=contact_constants(normals, c.mu))  # fmt: skip

    def cost(self, c):
        """``−Σ ρ_k/(M−1)`` plus the torque regulariser and ``motion_weight`` × the motion cost."""
        f = -ca.sum2(c.extra["rho"]) / (c.task.knots - 1) + TORQUE_REGULARISER * torque_cost(c)
        w = motion_weight_of(c.options, DEFAULT_MOTION_WEIGHT)
        return (f + w * motion_cost(c) if w else f), {}

    def set_bounds(self, p):
        """``ρ ≥ 0``; the gains of swing feet are 0."""
        contacts, M = p.robot.spec.contact_frames, p.knots
        k_lo, k_hi = np.full((9 * len(contacts), M - 1), -np.inf), np.full((9 * len(contacts), M - 1), np.inf)
        for k in range(M - 1):
            swing = tuple(c for c in contacts if c not in p.stance(k))
            k_lo[k_rows(contacts, swing), k] = k_hi[k_rows(contacts, swing), k] = 0.0
        p.pack(p.lbx, "rho", np.zeros((1, M - 1)))
        p.pack(p.lbx, "K", k_lo)
        p.pack(p.ubx, "K", k_hi)

    def warm_start(self, problem, previous, x0):
        """``ρ_k, K̄_λ,k`` of the affine SUF of the previous trajectory at every knot (0 where invalid)."""
        robot, M = problem.robot, problem.knots
        contacts = robot.spec.contact_frames
        solver = SufBatchSolver(robot)
        rho, K = np.zeros(M - 1), np.zeros((9 * len(contacts), M - 1))
        for k in range(M - 1):
            res = solver.solve(previous.trajectory.state(robot, k), explain=False)
            if res.ok:
                rho[k] = res.rho
                Kbar = np.zeros((3 * len(contacts), 3))
                Kbar[stance_rows(contacts, problem.stance(k))] = res.K_lambda_bar
                K[:, k] = Kbar.ravel(order="F")
        x0 = x0.copy()
        problem.pack(x0, "rho", rho[None, :])
        problem.pack(x0, "K", K)
        return x0


OBJECTIVE = SufExact()
