"""``suf bench compare``: the surrogate-cost planner against the exact bilevel formulation.

For each robot and task, on held-out task instances (drawn from
:data:`datagen.instances.COMPARE_STREAM`, a random stream no dataset uses), it solves
feasible → torque once, then warm-starts ``suf-exact``, ``suf-surrogate`` (affine-SUF
network) and ``suf-surrogate-true`` (ρ* network) from the torque solution. Every
trajectory is judged at every knot by the exact affine SUF and by certified ρ* bounds
(DESIGN §3.1–3.2, §4), computed after the solve, never by the network. It also times surrogate inference
against the exact SUF solve.
"""

from __future__ import annotations

import json
import platform
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
from tqdm import tqdm

from bench.files import write_atomic
from bench.inference import inference_timing
from bench.machine import run_conditions
from datagen.instances import COMPARE_STREAM, InstanceSamplerConfig, instance_rng, sample_instance
from surrogate.cost import SurrogateCost
from surrogate.errors import InvalidConfig, PlanFailed
from trajopt.defaults import DEFAULTS
from trajopt.model.robots import Robot, load_robot
from trajopt.reports.tables import markdown_table
from trajopt.suf.vertex import DIRECTION_COUNTS
from trajopt.transcription.chain import ChainResult, plan
from trajopt.transcription.judge import judge_result
from trajopt.transcription.objectives import registry
from trajopt.transcription.objectives.configured import ConfiguredObjective
from trajopt.transcription.objectives.suf_surrogate import load_surrogate
from trajopt.transcription.solve import SolveOptions, TrajOptResult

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
    return objective if target == "affine" else f"{objective}-{target}"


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
    affine_only = cfg.target == "affine"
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


SOLVED = ("Solve_Succeeded", "Solved_To_Acceptable_Level")


def _mean(records: list[dict], key: str, instances: set[int]) -> float:
    values = [r[key] for r in records if r["instance"] in instances]
    return float(np.mean(values)) if values else float("nan")


def summarise(result: dict) -> list[dict]:
    """Per robot, task and objective: means over instances, and the share of the exact gain.

    Means are over the instances that all three objectives solved, so they compare like
    with like.
    """
    recs = result["records"]
    rows = []
    keys = sorted({(r["robot"], r["task"]) for r in recs}, key=lambda k: (k[0] != "anymal_kinova", k))
    for robot, task in keys:
        group = [r for r in recs if r["robot"] == robot and r["task"] == task]
        directions = tuple({int(r["objective"].rsplit("-", 1)[1]) for r in group
                            if r["objective"].startswith("suf-vertex-")})  # fmt: skip
        present = [o for o in objective_labels(directions) if any(r["objective"] == o for r in group)]
        by = {o: [r for r in group if r["objective"] == o] for o in present}
        ok = {o: [r for r in by[o] if r["status"] in SOLVED] for o in present}
        common = set.intersection(*({r["instance"] for r in ok[o]} for o in present))
        torque = {m: _mean(ok["torque"], m, common) for m in ("suf_mean", "true_mean")}
        exact = {m: _mean(ok["suf-exact"], m, common) for m in ("suf_mean", "true_mean", "ipopt_time")}
        torque_of = {r["instance"]: r["suf_mean"] for r in ok["torque"]}
        true_of = {o: {r["instance"]: r["true_mean"] for r in ok[o]} for o in present}
        exact_planners = [o for o in present if o.startswith(EXACT_RHO_STAR_PLANNERS)]
        best = max(exact_planners, key=lambda o: _mean(ok[o], "true_mean", common))
        for o in present:
            row = {"robot": robot, "task": task, "objective": o, "solved": f"{len(ok[o])}/{len(by[o])}",
                   "instances_compared": len(common)}  # fmt: skip
            row["below_torque"] = sum(
                1 for r in ok[o] if r["instance"] in torque_of and r["suf_mean"] < torque_of[r["instance"]]
            )
            for key in ("ipopt_time", "chain_time", "setup_time", "iterations", "suf_mean", "suf_min",
                        "true_mean", "true_min", "pred_error_mean", "pred_error_abs"):  # fmt: skip
                row[key] = _mean(ok[o], key, common)
            for m, share in (("suf_mean", "gain_share"), ("true_mean", "true_gain_share")):
                gain_exact = exact[m] - torque[m]
                row[share] = (row[m] - torque[m]) / gain_exact if gain_exact > 0 else float("nan")
            row["true_vs_exact"] = row["true_mean"] - exact["true_mean"]
            row["time_vs_exact"] = row["ipopt_time"] / exact["ipopt_time"]
            best_mean, best_torque = _mean(ok[best], "true_mean", common), torque["true_mean"]
            row["best_exact"] = best
            row["true_vs_best"] = row["true_mean"] / best_mean - 1.0
            row["true_best_gain_share"] = (
                (row["true_mean"] - best_torque) / (best_mean - best_torque) if best_mean > best_torque
                else float("nan")
            )  # fmt: skip
            mine = [n for n in sorted(common) if n in true_of[o]]
            row["true_ge_exact"] = sum(1 for n in mine if true_of[o][n] >= true_of["suf-exact"][n])
            row["true_beats_best_3pct"] = sum(1 for n in mine if true_of[o][n] >= 1.03 * true_of[best][n])
            row["true_below_torque"] = sum(1 for n in mine if true_of[o][n] < true_of["torque"][n])
            rows.append(row)
    return rows


def _percent(value: float) -> str:
    return f"{100 * value:.0f} %" if np.isfinite(value) else "-"


def tables(result: dict) -> str:
    """Markdown report."""
    header = ("robot", "task", "objective", "solved", "IPOPT time [s]", "× suf-exact time", "chain time [s]",
              "set-up [s]", "iterations", "affine SUF mean [N]", "affine SUF min [N]", "share of exact gain",
              "ρ* mean [N]", "ρ* min [N]", "ρ* − suf-exact's ρ* [N]", "share of exact ρ* gain",
              "ρ̂ − label mean [N]", "mean abs(ρ̂ − label) [N]", "below torque")  # fmt: skip
    body = [
        (r["robot"], r["task"], r["objective"], r["solved"], r["ipopt_time"],
         f"{r['time_vs_exact']:.2f}" if r["objective"] != "torque" else "-", r["chain_time"],
         r["setup_time"], r["iterations"], r["suf_mean"], r["suf_min"],
         _percent(r["gain_share"]) if r["objective"] != "torque" else "-",
         r["true_mean"], r["true_min"], r["true_vs_exact"],
         _percent(r["true_gain_share"]) if r["objective"] != "torque" else "-",
         r["pred_error_mean"], r["pred_error_abs"],
         f"{r['below_torque']}/{r['solved'].split('/')[0]}" if r["objective"] != "torque" else "-")
        for r in summarise(result)
    ]  # fmt: skip
    speed = [
        (name, 1e3 * t["exact_suf_s"], 1e6 * t["surrogate_single_s"], 1e6 * t["surrogate_batched_s"],
         t["batch"], f"{t['speedup_single']:.0f}×", f"{t['speedup_batched']:.0f}×")
        for name, t in result["inference"].items()
    ]  # fmt: skip
    cfg = result["config"]
    text = (
        f"Held-out instances: {cfg['instances']} per task, {cfg['knots']} knots, stream {COMPARE_STREAM}. "
        "Both metrics are exact and post hoc, at every knot of the returned trajectory: the affine SUF "
        "(DESIGN §3.1, Clarabel) and the certified lower bound of the true SUF ρ* (DESIGN §3.2, tolerance "
        f"{DEFAULTS.rho_star_tol} N). suf-surrogate plans with the affine-SUF checkpoint, "
        "suf-surrogate-true with the ρ* checkpoint. "
        "'share of exact gain' = (mean − torque's) / (suf-exact's − torque's), per metric. "
        "Means are over the instances every objective solved. IPOPT time is the objective's own solve, "
        "warm-started from torque; × suf-exact time is its ratio to suf-exact's; chain time adds feasible "
        "and torque; set-up is building the problem and the solver (symbolic, once per problem). "
        "below torque: solved instances whose exact SUF mean is below torque's (the warm start). "
        "ρ̂ − label: the network's prediction minus the exact value of the label it learned, on the same "
        "trajectory (torque and suf-exact rows: the affine network's).\n\n"
    )
    text += markdown_table(header, body) + "\n\n## Inference (CPU, one thread)\n\n"
    speed_header = ("robot", "exact SUF [ms/state]", "ρ̂ single [µs]", "ρ̂ batched [µs/state]", "batch",
                    "speed-up single", "speed-up batched")  # fmt: skip
    return text + markdown_table(speed_header, speed) + "\n"


def true_tables(result: dict) -> str:
    """Markdown report of the ρ* comparison (``--target true``)."""
    header = ("robot", "task", "objective", "solved", "ρ* mean [N]", "ρ* min [N]", "affine SUF mean [N]",
              "share of best exact ρ* gain", "ρ* vs best exact", "ρ* ≥ suf-exact's", "≥ +3 % over best exact",
              "ρ* below torque", "IPOPT time [s]", "× suf-exact time", "chain time [s]", "set-up [s]",
              "iterations", "ρ̂ − ρ* mean [N]")  # fmt: skip
    rows = summarise(result)
    body = [
        (r["robot"], r["task"], r["objective"], r["solved"], r["true_mean"], r["true_min"], r["suf_mean"],
         _percent(r["true_best_gain_share"]) if r["objective"] != "torque" else "-",
         f"{100 * r['true_vs_best']:+.1f} %", f"{r['true_ge_exact']}/{r['instances_compared']}",
         f"{r['true_beats_best_3pct']}/{r['instances_compared']}",
         f"{r['true_below_torque']}/{r['instances_compared']}", r["ipopt_time"],
         f"{r['time_vs_exact']:.2f}" if r["objective"] != "torque" else "-", r["chain_time"], r["setup_time"],
         r["iterations"], r["pred_error_mean"])
        for r in rows
    ]  # fmt: skip
    cfg = result["config"]
    best = sorted({(r["task"], r["best_exact"]) for r in rows})
    text = (
        f"Held-out instances: {cfg['instances']} per task, {cfg['knots']} knots, stream {COMPARE_STREAM}. "
        "Every plan is judged after the solve, at every knot, by the certified lower bound of the true SUF "
        f"ρ* (DESIGN §3.2, tolerance {DEFAULTS.rho_star_tol} N) and the affine SUF (§3.1). suf-vertex-N "
        "maximises the vertex-rule bound with an N-vertex polytope (§3.4), warm-started from suf-exact's "
        "plan: its IPOPT time is its own solve, its chain time adds feasible, torque and suf-exact. "
        "suf-surrogate-true plans with the ρ* checkpoint, warm-started from torque. Best exact ρ* planner "
        "(the exact row with the largest mean ρ*): "
        + ", ".join(f"{t}: {b}" for t, b in best)
        + ". 'share of best exact ρ* gain' = (ρ* mean − torque's) / (best exact's − torque's); "
        "'≥ +3 % over best exact' and 'ρ* ≥ suf-exact's' count instances; means are over the instances "
        "every objective solved.\n\n"
    )
    return text + markdown_table(header, body) + "\n"


def write_compare(result: dict, out: Path) -> None:
    """Write ``out`` (Markdown: the affine or the ρ* report, by the run's target) and its ``.json``."""
    out.parent.mkdir(parents=True, exist_ok=True)
    if result["config"].get("target") == "true":
        title, body = "Planning for the true SUF ρ* (`suf bench compare --target true`)", true_tables(result)
    else:
        title, body = "Surrogate vs exact bilevel formulation (`suf bench compare`)", tables(result)
    write_atomic(out, f"# {title}\n\n{body}")
    payload = {**result, "summary": summarise(result)}
    write_atomic(out.with_suffix(".json"), json.dumps(payload, indent=2) + "\n")
