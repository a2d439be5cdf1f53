"""The two sources of labelled rows: random stances, and knots of optimised plans.

Each function turns one shard's worth of work into rows of :data:`datagen.schema.SCHEMA`.
Both are pure functions of ``(robot, seed, shard, config)``, so a resumed run rebuilds a
missing shard exactly. :func:`relabel_rows` re-labels the rows of another dataset's shard.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field

import numpy as np

from datagen.instances import InstanceSamplerConfig, instance_rng, sample_instance
from datagen.labels import (
    AFFINE_LABELS,
    TRUE_LABELS,
    affine_columns,
    affine_with_gradients,
    computes,
    gradient_columns,
    label_best,
    label_cone,
    label_true,
    state_from_row,
    true_columns,
)
from datagen.storage import read_shard
from surrogate.errors import EquilibriumInfeasible, InvalidState, PlanFailed, SamplingFailed
from trajopt.defaults import DEFAULTS
from trajopt.metrics.cone_volume import ForceCone
from trajopt.model.contacts import AllContacts
from trajopt.model.equilibrium import contact_equilibrium
from trajopt.model.kinematics import stance_jacobians
from trajopt.model.robots import Robot
from trajopt.model.stances import StanceSamplerConfig, sample_stances
from trajopt.model.state import StanceState
from trajopt.suf.affine import SufBatchSolver
from trajopt.transcription.chain import plan
from trajopt.transcription.judge import judge_result
from trajopt.transcription.objectives import get_objective
from trajopt.transcription.objectives.configured import ConfiguredObjective
from trajopt.transcription.solve import SolveOptions, TrajOptResult

GRADIENT_STREAM = 7
"""Third entropy word of the random directions of gradient labels (rows keep their own stream)."""


@dataclass(frozen=True)
class MotionConfig:
    """Velocities and accelerations of the dynamic share of the ``stances`` source."""

    dynamic_fraction: float = 0.5
    """Share of stances given a random motion; the rest are static."""
    velocity: float = 0.5
    """Half-range [rad/s, m/s] of each generalised velocity before projection."""
    acceleration: float = 3.0
    """Half-range [rad/s², m/s²] of each generalised acceleration before projection."""


@dataclass
class ShardStats:
    """What happened while building one shard (besides the rows)."""

    rejected: Counter = field(default_factory=Counter)
    plans: Counter = field(default_factory=Counter)


def _row(robot: Robot, state: StanceState, v, labels: dict, **provenance) -> dict:
    full = AllContacts.of_state(robot.spec.contact_frames, state)
    return {
        "robot": robot.name,
        "q": state.q.tolist(), "v": np.asarray(v, float).tolist(), "tau": state.tau.tolist(),
        "lam": full.lam.tolist(), "contact_mask": full.mask.tolist(),
        "normals": full.normals.ravel().tolist(),
        "mu": float(state.mu), **labels, **provenance,
    }  # fmt: skip


def _nullspace_motion(robot: Robot, data, state: StanceState, rng, cfg: MotionConfig):
    """Random ``(v, v̇)`` with the stance feet still: both projected on the null space of ``J_s``."""
    nv = robot.model.nv
    v = rng.uniform(-1, 1, nv) * cfg.velocity
    a = rng.uniform(-1, 1, nv) * cfg.acceleration
    J_s = stance_jacobians(robot, data, state.q, state.contacts, robot.spec.ee_frame).J_s
    if J_s.shape[0]:
        N = np.eye(nv) - np.linalg.pinv(J_s) @ J_s
        v, a = N @ v, N @ a
    return v, a


def stance_rows(
    robot: Robot,
    seed: int,
    shard: int,
    size: int,
    sampler: StanceSamplerConfig,
    motion: MotionConfig,
    label: str = "affine",
    tol: float = DEFAULTS.rho_star_tol,
    gradients: int = 0,
    cone: ForceCone | None = None,
) -> tuple[list[dict], ShardStats]:
    """``size`` labelled random stances; a share of them moving (see :class:`MotionConfig`).

    ``label`` and ``tol`` as in :mod:`datagen.labels`; ``gradients`` directional derivatives
    of the affine SUF per row (:mod:`trajopt.suf.sensitivity`), from their own random stream.

    A moving draw whose forces leave the pyramids or whose torques exceed the limits is
    replaced by its static stance (the row's ``v`` is then zero); such draws are counted.
    """
    rng = np.random.default_rng([seed, shard])
    grad_rng = np.random.default_rng([seed, shard, GRADIENT_STREAM])
    stances, sampled = sample_stances(robot, size, rng, sampler)
    stats = ShardStats(rejected=Counter(sampled.rejected))
    if len(stances) < size:
        raise SamplingFailed(f"the stance sampler kept {len(stances)} of {size} after {sampled.tried} draws")
    solver = SufBatchSolver(robot)
    data = robot.model.createData()
    rows = []
    for i, drawn in enumerate(stances):
        state, v = drawn.state, np.zeros(robot.model.nv)
        if rng.uniform() < motion.dynamic_fraction:
            v_try, a_try = _nullspace_motion(robot, data, state, rng, motion)
            try:
                moving = contact_equilibrium(
                    robot, state.q, v_try, a_try, state.contacts, state.mu, state.normals
                )
                if np.all(np.abs(moving.tau) <= robot.tau_max):
                    state, v = moving, v_try
                else:
                    stats.rejected["moving draw over a torque limit"] += 1
            except EquilibriumInfeasible:
                stats.rejected["moving draw without forces in the pyramids"] += 1
        if label in AFFINE_LABELS:
            affine, grads = affine_with_gradients(solver, state, grad_rng, gradients)
        else:
            affine, grads = None, gradient_columns(None)
        labels = {**affine_columns(affine), **grads, **label_true(robot, state, label, tol),
                  **label_cone(robot, state, cone), **label_best(robot, state, label)}  # fmt: skip
        rows.append(
            _row(
                robot, state, v, labels, source="stances", instance_id=f"stances/{seed}/{shard}/{i}",
                task="", objective="", seed=seed, shard=shard, knot=-1, slope_deg=drawn.slope_deg,
                plan_status="", rho_pred=float("nan"),
            )
        )  # fmt: skip
    return rows, stats


def _knot_rows(result: TrajOptResult, instance_id: str, seed: int, shard: int, surrogate, label: str,
               tol: float, gradients: int = 0, grad_rng=None, cone: ForceCone | None = None
               ) -> list[dict]:  # fmt: skip
    """One row per knot of a solve, labelled by :func:`~trajopt.transcription.judge.judge`.

    ``gradients`` > 0 adds that many directional derivatives of the affine SUF per knot.
    """
    problem, traj = result.problem, result.trajectory
    j = judge_result(result, surrogate, rho_star=label in TRUE_LABELS, tol=tol)
    solver = SufBatchSolver(problem.robot) if gradients and label in AFFINE_LABELS else None
    rows = []
    for k, state in enumerate(j.states):
        grads = gradient_columns(None)
        if solver is not None:
            grads = affine_with_gradients(solver, state, grad_rng, gradients)[1]
        labels = {**affine_columns(j.affine_results[k] if label in AFFINE_LABELS else None), **grads,
                  **true_columns(j.rho_star_results[k] if j.rho_star_results else None),
                  **label_cone(problem.robot, state, cone),
                  **label_best(problem.robot, state, label)}  # fmt: skip
        rows.append(
            _row(
                problem.robot, state, traj.v[k], labels, source="plans", instance_id=instance_id,
                task=problem.task.name, objective=result.objective, seed=seed, shard=shard, knot=k,
                slope_deg=float(problem.task.slope_deg), plan_status=result.status,
                rho_pred=float(j.prediction[k]) if j.prediction is not None else float("nan"),
            )
        )  # fmt: skip
    return rows


def plan_rows(
    robot: Robot,
    seed: int,
    shard: int,
    size: int,
    instances: InstanceSamplerConfig,
    objectives: tuple[str, ...],
    surrogate=None,
    options: SolveOptions | None = None,
    label: str = "affine",
    tol: float = DEFAULTS.rho_star_tol,
    gradients: int = 0,
    cone: ForceCone | None = None,
    stride: int | None = None,
) -> tuple[list[dict], ShardStats]:
    """Every knot of the ``objectives`` solutions of ``size`` random task instances.

    Shard ``shard``'s instances are numbered from ``shard × stride``: ``stride`` is the dataset's
    shard size (default ``size``), so that a last, shorter shard draws instances of its own.

    ``gradients``: directional derivatives of the affine SUF per knot (as :func:`stance_rows`).

    ``suf-exact`` runs the chain feasible → torque → suf-exact and ``suf-surrogate`` the
    chain feasible → torque → suf-surrogate (needs ``surrogate``); every requested objective
    found in a chain is labelled. A failed solve (whatever its objective) keeps its knots,
    with IPOPT's status in ``plan_status``, unless they are not valid states (a failed solve
    can stop off the unit quaternion; counted in the plan statuses); the chain stops there.
    """
    stats = ShardStats()
    options = options or SolveOptions(max_iter=DEFAULTS.datagen_max_iter)
    chains = [o for o in objectives if not any(o in get_objective(other).chain for other in objectives)]
    rows: list[dict] = []
    grad_rng = np.random.default_rng([seed, shard, GRADIENT_STREAM])
    for i in range(size):
        index = shard * (stride or size) + i
        task = sample_instance(robot, instance_rng(seed, index), instances)
        instance_id = f"plans/{seed}/{index}"
        for final in chains:
            learned = get_objective(final).needs_checkpoint
            own = ConfiguredObjective(final, surrogate=surrogate if learned else None)
            try:
                chain, failed = plan(robot, task, own, options=options).steps, None
            except PlanFailed as exc:
                chain, failed = [exc.result], exc.result
            for result in chain:
                if result.objective in objectives or result is failed:
                    planner = surrogate if get_objective(result.objective).needs_checkpoint else None
                    try:
                        rows += _knot_rows(result, instance_id, seed, shard, planner, label, tol, gradients,
                                           grad_rng, cone)  # fmt: skip
                    except InvalidState:  # a failed solve can stop anywhere, e.g. off the unit quaternion
                        if result is not failed:
                            raise
                        stats.plans[f"{result.objective}: {result.status} (knots not valid states)"] += 1
                        continue
                    stats.plans[f"{result.objective}: {result.status}"] += 1
    return rows, stats


def relabel_rows(
    robot: Robot,
    parent: str,
    shard: int,
    label: str,
    tol: float,
    gradients: int = 0,
    seed: int = 0,
    cone: ForceCone | None = None,
) -> tuple[list[dict], ShardStats]:
    """The rows of shard ``shard`` of dataset ``parent``, with the labels ``label`` recomputed.

    The state and provenance columns are the parent's; the labels not asked for are kept.
    ``gradients`` > 0 (affine labels) also labels that many directional derivatives per row.
    """
    table = read_shard(parent, shard)
    solver = SufBatchSolver(robot)
    grad_rng = np.random.default_rng([seed, shard, GRADIENT_STREAM])
    rows = []
    for row in table.to_pylist():
        state = state_from_row(robot, row)
        if label in AFFINE_LABELS:
            affine, grads = affine_with_gradients(solver, state, grad_rng, gradients)
            row.update(affine_columns(affine))
            if gradients:
                row.update(grads)
        if label in TRUE_LABELS:
            row.update(label_true(robot, state, label, tol))
        if cone is not None:
            row.update(label_cone(robot, state, cone))
        if computes(label, "best"):
            row.update(label_best(robot, state, label))
        rows.append(row)
    return rows, ShardStats()
