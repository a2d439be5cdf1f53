"""``suf bench compare``: the surrogate-cost planner against the exact bilevel formulation.

For each robot and task, on held-out task instances (drawn from
:data:`datagen.instances.COMPARE_STREAM`, a random stream no dataset uses), it solves
feasible → torque once, then warm-starts ``suf-exact``, ``suf-surrogate`` (affine-SUF
network) and ``suf-surrogate-true`` (ρ* network) from the torque solution. Every
trajectory is judged at every knot by the exact affine SUF and by certified ρ* bounds
(DESIGN §3.1–3.2, §4), computed after the solve, never by the network. It also times surrogate inference
against the exact SUF solve. The report (means, Markdown, JSON) is :mod:`bench.compare_report`.
"""

from __future__ import annotations

import platform
from argparse import Namespace
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
from tqdm import tqdm

from bench.inference import inference_timing
from bench.machine import run_conditions
from datagen.instances import COMPARE_STREAM, InstanceSamplerConfig, instance_rng, sample_instance
from surrogate.cost import SurrogateCost
from surrogate.errors import InvalidConfig, PlanFailed
from trajopt.defaults import DEFAULTS
from trajopt.measures import get_target
from trajopt.model.robots import Robot, load_robot
from trajopt.suf.vertex import DIRECTION_COUNTS
from trajopt.transcription.chain import ChainResult, plan
from trajopt.transcription.judge import judge_result
from trajopt.transcription.objectives import registry
from trajopt.transcription.objectives.configured import ConfiguredObjective
from trajopt.transcription.solve import SolveOptions, TrajOptResult
from trajopt.transcription.surrogate_binding import load_surrogate

TARGETS = ("affine", "true")
"""Labels a surrogate may have learned; each gives its own rows (``suf-surrogate-true``: the ρ* one)."""


def objective_labels(vertex_directions: tuple[int, ...] = ()) -> tuple[str, ...]:
    """Row labels in table order: baselines, suf-vertex per polytope, checkpoint objectives per target."""
    with_checkpoint = [o.name for o in registry().values() if o.needs_checkpoint]
    vertex = tuple(vertex_label(n) for n in sorted(vertex_directions))
    return ("torque", "suf-exact", *vertex, *(label_of(o, t) for o in with_checkpoint for t in TARGETS))


def vertex_label(directions: int) -> str:
    """Row label of ``suf-vertex`` with an ``N``-vertex polytope."""
    return f"suf-vertex-{directions}"


EXACT_RHO_STAR_PLANNERS = ("suf-exact", "suf-vertex-")
"""Label prefixes of the exact planners among which the best exact ρ* planner is picked."""


@dataclass
class SolveRecord:
    """One objective on one instance, judged by the exact SUF."""

    robot: str
    task: str
    instance: int
    objective: str
    status: str
    ipopt_time: float
    """Seconds in IPOPT for this objective's own solve."""
    chain_time: float
    """Seconds in IPOPT for the whole chain (feasible + torque [+ this objective])."""
    setup_time: float
    iterations: int
    suf_mean: float = float("nan")
    suf_min: float = float("nan")
    max_dynamics_defect: float = float("nan")
    pred_error_mean: float = float("nan")
    """Mean of ρ̂ − ρ over the knots (positive: the network is optimistic)."""
    pred_error_abs: float = float("nan")
    """Mean |ρ̂ − ρ| over the knots."""
    true_mean: float = float("nan")
    """Mean over the knots of the certified lower bound of ρ* (DESIGN §3.2)."""
    true_min: float = float("nan")
    true_failed_knots: int = 0


@dataclass
class CompareConfig:
    """What ``suf bench compare`` runs."""

    tasks: dict[str, tuple[str, ...]] = field(
        default_factory=lambda: {"anymal_kinova": ("pick-place", "hand-wheel"), "panda": ("arm-line",)}
    )
    checkpoints: dict[str, str] = field(
        default_factory=lambda: {"anymal_kinova": "checkpoints/anymal_kinova", "panda": "checkpoints/panda"}
    )
    true_checkpoints: dict[str, str] = field(
        default_factory=lambda: {
            "anymal_kinova": "checkpoints/anymal_kinova-true",
            "panda": "checkpoints/panda-true",
        }
    )
    """ρ* surrogates (``suf-surrogate-true``); a robot without one skips that objective."""
    instances: int = DEFAULTS.compare_instances
    knots: int = DEFAULTS.compare_knots
    inference_states: int = 10_000
    target: str = "affine"
    """``affine``: every surrogate and the affine-SUF table; ``true``: the ρ* comparison (torque,
    suf-exact, suf-vertex per ``vertex_directions``, suf-surrogate-true) and its table."""
    vertex_directions: tuple[int, ...] = ()
    """suf-vertex polytopes to run, each warm-started from suf-exact (``true`` default: 12, 42)."""

    def __post_init__(self) -> None:
        if self.target not in TARGETS:
            raise InvalidConfig(f"compare target must be one of {TARGETS}, got {self.target!r}")
        bad = [n for n in self.vertex_directions if n not in DIRECTION_COUNTS]
        if bad:
            raise InvalidConfig(f"suf-vertex directions must be in {tuple(DIRECTION_COUNTS)}, got {bad}")


def _record(
    robot, task_name, i, objective, result: TrajOptResult, chain_time: float, surrogate
) -> SolveRecord:
    """Judge one solution by both exact metrics; the network's error against the label it learned."""
    j = judge_result(result, surrogate)
    rec = SolveRecord(robot.name, task_name, i, objective, result.status, result.wall_time, chain_time,
                      result.setup_time, result.iterations, j.affine_stats["mean"], j.affine_stats["min"],
                      j.validation.dynamics_defect)  # fmt: skip
    true = j.rho_star[:, 0]
    if np.isfinite(true).any():
        rec.true_mean, rec.true_min = float(np.nanmean(true)), float(np.nanmin(true))
    rec.true_failed_knots = int(np.sum(~np.isfinite(true)))
    if surrogate is not None:
        err = j.prediction_error
        rec.pred_error_mean, rec.pred_error_abs = float(np.nanmean(err)), float(np.nanmean(np.abs(err)))
    return rec


def _failed(robot, task_name, i, objective, exc: PlanFailed, chain_time: float) -> SolveRecord:
    r = exc.result
    return SolveRecord(robot.name, task_name, i, objective, r.status, r.wall_time, chain_time + r.wall_time,
                       r.setup_time, r.iterations)  # fmt: skip


def label_of(objective: str, target: str) -> str:
    """Row label of an objective planning with a surrogate of ``target`` (``suf-surrogate-true``)."""
    return objective + get_target(target).suffix


def compare_instance(robot: Robot, task, i: int, surrogates: list[SurrogateCost], options: SolveOptions,
                     vertex_directions: tuple[int, ...] = ()):  # fmt: skip
    """Records of torque, suf-exact, suf-vertex per polytope and each checkpoint objective, on one instance.

    The first surrogate also reports its error on the torque and suf-exact plans. suf-vertex is
    warm-started from suf-exact's plan (its chain), or from torque's where suf-exact failed; its
    chain time includes suf-exact's.
    """
    try:
        chain = plan(robot, task, "torque", options=options)
    except PlanFailed as exc:
        return [_failed(robot, task.name, i, "torque", exc, 0.0)]
    torque, base = chain.final, chain.ipopt_time
    reference = surrogates[0] if surrogates else None
    records = [_record(robot, task.name, i, "torque", torque, base, reference)]
    runs = [("suf-exact", None)] + [
        (o.name, s) for o in registry().values() if o.needs_checkpoint for s in surrogates
    ]
    exact = None
    for objective, surrogate in runs:
        name = objective if surrogate is None else label_of(objective, surrogate.target)
        try:
            own = plan(robot, task, ConfiguredObjective(objective, surrogate=surrogate), start_from=chain,
                       options=options)  # fmt: skip
            r = own.final
            records.append(_record(robot, task.name, i, name, r, base + r.wall_time, surrogate or reference))
            exact = own if objective == "suf-exact" else exact
        except PlanFailed as exc:
            records.append(_failed(robot, task.name, i, name, exc, base))
        if objective == "suf-exact":
            records += _vertex_records(robot, task, i, exact or chain, base, options, vertex_directions,
                                       reference)  # fmt: skip
    return records


def _vertex_records(robot, task, i, start: ChainResult, base: float, options, directions, reference):
    """suf-vertex with each polytope, warm-started from ``start`` (suf-exact's plan, else torque's)."""
    records = []
    before = base + (start.final.wall_time if start.final.objective == "suf-exact" else 0.0)
    for n in directions:
        try:
            vertex = ConfiguredObjective("suf-vertex", {"directions": n})
            r = plan(robot, task, vertex, start_from=start, options=options).final
            records.append(_record(robot, task.name, i, vertex_label(n), r, before + r.wall_time, reference))
        except PlanFailed as exc:
            records.append(_failed(robot, task.name, i, vertex_label(n), exc, before))
    return records


def run_compare(cfg: CompareConfig, progress: bool = True) -> dict:
    """All records and inference timings, per robot."""
    options = SolveOptions()
    out: dict = {"config": asdict(cfg), "records": [], "inference": {}, "checkpoints": {},
                 "machine": run_conditions(),
                 "python": platform.python_version()}  # fmt: skip
    jobs = [(r, t, i) for r, tasks in cfg.tasks.items() for t in tasks for i in range(cfg.instances)]
    robots = {name: load_robot(name) for name in cfg.tasks}
    affine_only = get_target(cfg.target).primary
    surrogates = {name: [load_surrogate(robots[name], cfg.checkpoints[name])] if affine_only else []
                  for name in cfg.tasks}  # fmt: skip
    for name in cfg.tasks:
        if name in cfg.true_checkpoints:
            surrogates[name].append(load_surrogate(robots[name], cfg.true_checkpoints[name]))
        out["checkpoints"][name] = {
            label_of("suf-surrogate", s.target): {"path": s.path, "target": s.target,
                                                  "dataset_sha256": s.meta.dataset_sha256,
                                                  "test_rmse": s.meta.metrics["test"]["rmse"]}
            for s in surrogates[name]
        }  # fmt: skip
    for robot_name, task_name, i in tqdm(jobs, desc="compare", unit="instance", disable=not progress):
        robot = robots[robot_name]
        inst = InstanceSamplerConfig(tasks=(task_name,), knots=(cfg.knots,))
        task = sample_instance(robot, instance_rng(COMPARE_STREAM, i), inst)
        records = compare_instance(robot, task, i, surrogates[robot_name], options, cfg.vertex_directions)
        out["records"] += [asdict(r) for r in records]
    for name, robot in robots.items():
        if not affine_only:  # the ρ* report has no inference section
            continue
        from trajopt.model.stances import sample_stances

        states = [s.state for s in sample_stances(robot, 200, np.random.default_rng(COMPARE_STREAM))[0]]
        out["inference"][name] = inference_timing(robot, surrogates[name][0], states,
                                                  cfg.inference_states)  # fmt: skip
    return out


def config_of(args: Namespace) -> CompareConfig:
    """The :class:`CompareConfig` of ``suf bench compare``'s options."""
    from bench.arguments import keyed_paths

    of_rho_star = get_target(args.target).of_rho_star
    directions = tuple(args.directions) if args.directions else ((12, 42) if of_rho_star else ())
    cfg = CompareConfig(instances=args.instances, knots=args.knots, target=args.target,
                        vertex_directions=directions)  # fmt: skip
    if args.robot:  # a robot of a spec file: its tasks, and checkpoints/NAME unless given
        for r in args.robot:
            if r not in cfg.tasks:
                robot = load_robot(r)
                cfg.tasks[r] = InstanceSamplerConfig().task_names(robot)
                cfg.checkpoints[r] = f"checkpoints/{robot.name}"
        cfg.tasks = {r: cfg.tasks[r] for r in args.robot}
    if args.task:
        cfg.tasks = {r: tuple(args.task) for r in cfg.tasks}
    robots = list(cfg.tasks)
    cfg.checkpoints.update(keyed_paths(args.checkpoint, robots, "--checkpoint"))
    cfg.true_checkpoints.update(keyed_paths(args.true_checkpoint, robots, "--true-checkpoint"))
    if args.no_true:
        if of_rho_star:
            raise InvalidConfig("--no-true drops the ρ* surrogate that --target true compares")
        cfg.true_checkpoints = {}
    return cfg


def run(args: Namespace) -> str:
    """``suf bench compare``: run the comparison, write ``--out`` and its JSON; returns the report."""
    from bench.compare_report import tables, true_tables, write_compare

    result = run_compare(config_of(args), progress=not args.quiet)
    write_compare(result, Path(args.out))
    return true_tables(result) if get_target(args.target).of_rho_star else tables(result)
