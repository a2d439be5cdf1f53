"""Coarse-to-fine warm starts: a solution on a coarse mesh interpolated onto a finer one (DESIGN §4.2).

Mesh-refinement practice: solve the chain on few knots, then solve only the final objective
on each finer mesh, starting from the previous level's solution interpolated in time. This
module interpolates only (solution values and multipliers); the sequence of solves is
:func:`trajopt.transcription.chain.plan`.
Knot blocks (``q``, ``v``: ``M`` columns) are interpolated at the knot times, interval blocks
(``τ``, ``λ``, ``ρ``, ``K`` …: ``M − 1`` columns, one per knot ``k < M − 1``) at their knot
times too, clamped at the ends; the base quaternion is renormalised. Blocks of any other
shape (footholds) are copied when their shapes agree. The objective's own warm start then
completes its variables from the interpolated trajectory (for ``suf-exact``, the exact
affine SUF at every fine knot), exactly as in the chain.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from scipy.interpolate import CubicSpline

from surrogate.errors import InvalidTask
from trajopt.model.contacts import stance_rows
from trajopt.model.kinematics import inverse_dynamics, stance_jacobians
from trajopt.transcription.initial_guess import warm_start
from trajopt.transcription.problem import TrajOptProblem
from trajopt.transcription.solve import Duals, TrajOptResult, trajectory_of
from trajopt.transcription.trajectory import Trajectory


@dataclass(frozen=True)
class InterpolatedStart:
    """What :func:`~trajopt.transcription.initial_guess.warm_start` reads of a previous solve."""

    blocks: dict[str, np.ndarray]
    trajectory: Trajectory


def _resample(values: np.ndarray, times_from: np.ndarray, times_to: np.ndarray) -> np.ndarray:
    """Each row interpolated linearly at ``times_to``; a block of no rows (no contacts) keeps its shape."""
    rows = [np.interp(times_to, times_from, row) for row in values]
    return np.array(rows).reshape(len(values), len(times_to))


def _spline(values: np.ndarray, times_from: np.ndarray, times_to: np.ndarray) -> np.ndarray:
    """Cubic spline through the columns (C²: the fine mesh's accelerations stay those of a smooth motion)."""
    if values.shape[1] < 4:
        return _resample(values, times_from, times_to)
    return CubicSpline(times_from, values, axis=1)(times_to)


def interpolate_blocks(coarse: TrajOptResult, problem: TrajOptProblem) -> dict[str, np.ndarray]:
    """The coarse solution's blocks on ``problem``'s mesh (same task and duration, other knots)."""
    return _resampled(coarse.blocks, coarse.problem, problem, values=True)


def _resampled(blocks: dict[str, np.ndarray], coarse: TrajOptProblem, problem: TrajOptProblem,
               values: bool) -> dict[str, np.ndarray]:  # fmt: skip
    """``blocks`` of ``coarse``'s layout in time onto ``problem``'s mesh.

    ``values``: they are a solution's values (``q`` by a cubic spline, the base quaternion
    renormalised); otherwise (multipliers) every block is interpolated linearly.
    """
    Mc, Mf = coarse.knots, problem.knots
    duration = coarse.task.duration
    if abs(problem.task.duration - duration) > 1e-12:
        raise InvalidTask(
            f"a refined mesh keeps the duration: {problem.task.duration} s against {duration} s"
        )
    tc, tf = np.linspace(0.0, duration, Mc), np.linspace(0.0, duration, Mf)
    out = {}
    for name, (_, shape) in problem.layout.items():
        if name not in blocks:
            continue
        block = blocks[name]
        if block.shape[1] == Mc and shape[1] == Mf:
            out[name] = (_spline if name == "q" and values else _resample)(block, tc, tf)
        elif block.shape[1] == Mc - 1 and shape[1] == Mf - 1:
            out[name] = _resample(block, tc[:-1], tf[:-1])
        elif block.shape == shape:
            out[name] = block.copy()
    if values and "q" in out and problem.robot.spec.floating_base:
        quat = out["q"][3:7]
        out["q"][3:7] = quat / np.linalg.norm(quat, axis=0)
    return out


def _block_key(name: str) -> str:
    """A constraint block's name without its knot (``EE position k=9`` → ``EE position``)."""
    return re.sub(r" k=\d+$", "", name)


def _columns_at(times: np.ndarray, columns: np.ndarray, at: np.ndarray) -> np.ndarray:
    """``columns`` (one per time) interpolated linearly at the times ``at``, clamped at the ends."""
    order = np.argsort(times)
    return np.array([np.interp(at, times[order], row[order]) for row in columns])


def interpolate_duals(coarse: TrajOptResult, problem: TrajOptProblem) -> Duals:
    """The coarse solve's multipliers on ``problem``'s mesh (DESIGN §4.2).

    Constraint rows: each block of the fine problem takes the coarse blocks of the same name
    (its knot left out) and rows per knot, and interpolates their columns linearly at its
    knots' times (clamped at the ends).
    A block of no knot is copied when a coarse one has its size. Bound multipliers follow the
    variable blocks, as :func:`interpolate_blocks` does the values. Rows that match nothing
    start at zero.

    Every cost is a mean over the knots, so the multiplier of a path constraint (one imposed
    at every knot) is a density times the step: it is scaled by ``(M_coarse − 1)/(M_fine − 1)``,
    and so are the bound multipliers. A point condition's, a difference equation's (the
    costate; :class:`~trajopt.transcription.builder.Block`) and a fixed variable's (the
    initial state) are kept as they are.
    """
    if coarse.duals is None or coarse.problem is None:
        raise InvalidTask("the coarse solve has no multipliers to interpolate")
    pc, Mc, Mf = coarse.problem, coarse.problem.knots, problem.knots
    step_c, step_f = 1.0 / (Mc - 1), 1.0 / (Mf - 1)
    scale = (Mc - 1) / (Mf - 1)
    g = np.zeros(problem.g.shape[0])
    for block in problem.blocks:
        same = [
            c for c in pc.blocks
            if _block_key(c.name) == _block_key(block.name)
            and (c.rows_per_knot, bool(c.knots)) == (block.rows_per_knot, bool(block.knots))
        ]  # fmt: skip
        if not same:
            continue
        if not block.knots:
            g[block.start : block.stop] = coarse.duals.g[same[0].start : same[0].stop]
            continue
        times = step_c * np.concatenate([c.knots for c in same])
        columns = np.hstack([coarse.duals.g[c.start : c.stop].reshape(len(c.knots), -1).T for c in same])
        row_scale = np.full((block.rows_per_knot, 1), 1.0 if block.point else scale)
        row_scale[slice(*block.costate_rows)] = 1.0
        fine = row_scale * _columns_at(times, columns, step_f * np.array(block.knots))
        g[block.start : block.stop] = fine.ravel(order="F")
    bounds = {name: pc.unpack(coarse.duals.x, name) for name in pc.layout}
    x = np.zeros(problem.x.shape[0])
    for name, value in _resampled(bounds, pc, problem, values=False).items():
        problem.pack(x, name, value)
    x[problem.lbx == problem.ubx] /= scale
    return Duals(g, scale * x)


def consistent_dynamics(problem: TrajOptProblem, blocks: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Interpolated blocks made to satisfy the fine mesh's defects (DESIGN §4.2).

    ``v_{k+1} = (q_{k+1} ⊖ q_k)/h`` closes the configuration defect; the stance forces get
    the least-norm change that balances the base rows of inverse dynamics (floating base);
    ``τ_k`` is then the joint rows of inverse dynamics. The interpolated forces stay where
    they were wherever they already balance the base.
    """
    robot, M, h = problem.robot, problem.knots, problem.task.step
    model, data = robot.model, robot.model.createData()
    contacts = robot.spec.contact_frames
    out = {name: value.copy() for name, value in blocks.items()}
    Q, V, lam, tau = out["q"], out["v"], out["lam"], out["tau"]
    for k in range(M - 1):
        V[:, k + 1] = pin.difference(model, Q[:, k], Q[:, k + 1]) / h
    nb = robot.n_base
    for k in range(M - 1):
        rows = stance_rows(contacts, problem.stance(k))
        J = np.zeros((3 * len(contacts), model.nv))
        if rows:
            J[rows] = stance_jacobians(robot, data, Q[:, k], problem.stance(k), robot.spec.ee_frame).J_s
        a = (V[:, k + 1] - V[:, k]) / h
        residual = inverse_dynamics(robot, data, Q[:, k], V[:, k], a, J, lam[:, k])
        if nb and rows:
            Jb = J[rows, :nb]
            lam[rows, k] += np.linalg.lstsq(Jb.T, residual[:nb], rcond=None)[0]
            residual = inverse_dynamics(robot, data, Q[:, k], V[:, k], a, J, lam[:, k])
        tau[:, k] = residual[nb:]
    return out


def refined_start(problem: TrajOptProblem, coarse: TrajOptResult, consistent: bool = False) -> np.ndarray:
    """Initial point on ``problem``'s mesh from a coarser solve of the same task.

    ``consistent``: repair the interpolated motion with :func:`consistent_dynamics` first.
    """
    blocks = interpolate_blocks(coarse, problem)
    missing = {"q", "v", "tau", "lam"} - set(blocks)
    if missing:
        raise InvalidTask(f"the coarse solve lacks the blocks {sorted(missing)} a refined start needs")
    if consistent:
        blocks = consistent_dynamics(problem, blocks)
    return warm_start(problem, InterpolatedStart(blocks, trajectory_of(problem, blocks)))
