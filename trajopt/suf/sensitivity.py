"""Sensitivities of the affine SUF from the program's optimal duals (envelope theorem, DESIGN §7).

The program is ``min qᵀx  s.t.  A(θ) x + s = b(θ), s ∈ K`` with ``ρ = −qᵀx*``. At a
solution with dual ``z``, ``dρ = zᵀ db − zᵀ dA x*`` for a change of the data alone, the
structure (cones, pinned rows) held fixed. The state's parameters are
``θ = (q_joints, τ, λ)`` with ``λ`` in the all-contacts layout (``3 n_c``, zero on a lifted
foot), the layout of a dataset row. ``dA`` and ``db`` along a direction ``u`` are central
differences of the assembled data (Jacobians, pyramids, slacks, margins), which costs two
assemblies per direction and no solve. Checked against re-solving at ``θ ± εu``.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import scipy.sparse as sp

from surrogate.errors import InvalidConfig
from trajopt.model.robots import Robot
from trajopt.model.state import StanceState
from trajopt.suf.affine import AffineSufResult, SufBatchSolver

STEP = 1e-6
"""Central-difference step along a direction (directions are O(1) in their scaled units)."""


def parameter_size(robot: Robot) -> int:
    """Length of ``θ = (q_joints, τ, λ_all)``."""
    return 2 * robot.nj + 3 * len(robot.spec.contact_frames)


def perturbed(robot: Robot, state: StanceState, u: np.ndarray, step: float) -> StanceState:
    """``state`` moved by ``step · u`` in ``θ`` (only the stance contacts' forces move)."""
    nj, frames = robot.nj, robot.spec.contact_frames
    q = state.q.copy()
    q[q.size - nj :] += step * u[:nj]
    tau = state.tau + step * u[nj : 2 * nj]
    lam_all = u[2 * nj :].reshape(-1, 3)
    lam = state.lam + step * np.concatenate([lam_all[frames.index(c)] for c in state.contacts] or [[]])
    return dataclasses.replace(state, q=q, tau=tau, lam=lam)


def directional_derivatives(
    solver: SufBatchSolver,
    state: StanceState,
    directions: np.ndarray,
    step: float = STEP,
    explain: bool = False,
) -> tuple[AffineSufResult, np.ndarray]:
    """The affine SUF of ``state`` and ``dρ/du`` for every row ``u`` of ``directions`` (P × |θ|).

    NaN derivatives when the SUF did not converge.
    """
    robot = solver.robot
    directions = np.atleast_2d(np.asarray(directions, float))
    if directions.shape[1] != parameter_size(robot):
        n = parameter_size(robot)
        raise InvalidConfig(f"directions must have {n} columns, got {directions.shape[1]}")
    result = solver.solve(state, explain=explain, keep_point=True)
    if not result.ok:
        return result, np.full(directions.shape[0], np.nan)
    point = result.point
    compiled = point.compiled
    out = np.empty(directions.shape[0])
    for p, u in enumerate(directions):
        A_up, b_up = solver.assemble(perturbed(robot, state, u, step), compiled)
        A_dn, b_dn = solver.assemble(perturbed(robot, state, u, -step), compiled)
        dA = sp.csc_matrix((A_up - A_dn, compiled.rows, compiled.indptr), shape=compiled.shape)
        out[p] = (point.z @ (b_up - b_dn) - point.z @ (dA @ point.x)) / (2 * step)
    return result, out


def random_directions(robot: Robot, state: StanceState, rng: np.random.Generator, count: int) -> np.ndarray:
    """``count`` random directions in ``θ``, each block in units of a tenth of its typical size.

    Joint angles in 0.1 rad, torques in 0.1 of their limits, forces in 0.1 of the robot's
    weight shared among the stance feet; zero on the forces of feet not in contact.
    """
    nj, frames = robot.nj, robot.spec.contact_frames
    weight = robot.total_mass * 9.81 / max(len(state.contacts), 1)
    stance = np.repeat([f in state.contacts for f in frames], 3).astype(float)
    scale = np.concatenate([np.full(nj, 0.1), 0.1 * robot.tau_max, 0.1 * weight * stance])
    return rng.standard_normal((count, scale.size)) * scale
