"""``suf bench chapter3``: the thesis' chapter-3 comparison of objectives g_A–g_F on a 7-DoF arm.

Panda, 1 s, 11 knots, the EE reaching from its nominal pose to a target 30 cm away on its
initial horizontal plane (``arm-line``), then 5 random target pairs (random horizontal
offsets of 20–35 cm, stream :data:`CHAPTER3_STREAM`), each without and with a payload at
the EE (default 2 kg, a point mass). Every objective starts from the same torque plan; every
plan is judged after the solve at every knot: torque expenditure, exact affine SUF, certified
ρ* and the exact cone volume vol(P′ ∩ C) (DESIGN §4.1).
"""

from __future__ import annotations

import dataclasses
from argparse import Namespace
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from tqdm import tqdm

from bench.machine import run_conditions
from bench.report import write_report
from surrogate.errors import InvalidConfig, PlanFailed
from trajopt.measures import get_measure, get_target
from trajopt.metrics.cone_volume import ForceCone
from trajopt.model.robots import load_robot
from trajopt.reports.figures import legend_below, pyplot, save_figure
from trajopt.reports.tables import markdown_table
from trajopt.transcription.chain import plan
from trajopt.transcription.judge import judge_result
from trajopt.transcription.objectives.configured import ConfiguredObjective
from trajopt.transcription.solve import SolveOptions
from trajopt.transcription.tasks import EETarget, get_task

CHAPTER3_STREAM = 7_000_003
"""Entropy word of the random target pairs (no dataset or comparison uses it)."""

OBJECTIVES = {
    "g_A": "torque",
    "g_B": "residual-torque",
    "g_C": "manipulability",
    "g_D": "force-polytope",
    "g_E": "suf-exact",
}
"""The thesis' labels of the package's objectives (g_F, the learned cone volume, joins with a checkpoint)."""


@dataclass(frozen=True)
class Chapter3Config:
    """What ``suf bench chapter3`` runs."""

    robot: str = "panda"
    payload_spec: str = "bench/specs/panda-2kg.toml"
    """The same robot with the payload (a spec file)."""
    random_pairs: int = 5
    knots: int = 11
    cone: ForceCone = field(default_factory=ForceCone)
    cone_checkpoints: tuple[str | None, str | None] = ("checkpoints/panda-cone", "checkpoints/panda-2kg-cone")
    """g_F: the learned cone-volume surrogate of the robot without and with the payload (None: no g_F row)."""


def instances(cfg: Chapter3Config) -> list:
    """The fixed ``arm-line`` instance, then ``random_pairs`` random horizontal targets."""
    base = get_task("arm-line").with_options(knots=cfg.knots, duration=1.0)
    out = [("fixed", base)]
    for i in range(cfg.random_pairs):
        rng = np.random.default_rng([CHAPTER3_STREAM, i])
        angle, length = rng.uniform(0, 2 * np.pi), rng.uniform(0.20, 0.35)
        offset = (float(length * np.cos(angle)), float(length * np.sin(angle)), 0.0)
        out.append((f"random {i}", base.with_options(targets=(EETarget(1.0, offset, True),))))
    return out


def _judge(robot, result, cone: ForceCone) -> dict:
    j = judge_result(result)
    volumes = get_measure("cone").compute_many(robot, j.states, cone=cone)
    tau = result.blocks["tau"]
    return {
        "status": result.status,
        "iterations": result.iterations,
        "ipopt_time": result.wall_time,
        "torque_expenditure": float(np.sum(tau * tau) / tau.shape[1]),
        "suf_mean": j.affine_stats["mean"],
        "suf_min": j.affine_stats["min"],
        "true_mean": float(np.nanmean(j.rho_star[:, 0])),
        "true_min": float(np.nanmin(j.rho_star[:, 0])),
        "cone_volume_mean": float(np.mean([v.volume if v.ok else np.nan for v in volumes])),
        "true_failed_knots": int(np.sum(~np.isfinite(j.rho_star[:, 0]))),
        "suf_profile": j.affine.tolist(),
        "time": (np.arange(len(j.states)) * result.trajectory.step).tolist(),
    }


def _cone_surrogate(robot, path: str, cone: ForceCone):
    """The g_F checkpoint, checked to predict the cone volume of the benchmark's cone."""
    from trajopt.transcription.surrogate_binding import load_surrogate

    surrogate = load_surrogate(robot, path)
    stored = surrogate.meta.training.get("cone")
    if not get_target(surrogate.target).needs_cone or stored != cone.as_dict():
        raise InvalidConfig(f"{path} predicts {surrogate.target} (cone {stored}), not the cone volume of "
                            f"{cone.as_dict()}")  # fmt: skip
    return surrogate


def _record(payload: str, name: str, label: str, objective: str, **values) -> dict:
    return {"payload": payload, "instance": name, "label": label, "objective": objective, **values}


def run_chapter3(cfg: Chapter3Config, progress: bool = True) -> dict:
    """Every objective on every instance, with and without the payload."""
    options = SolveOptions()
    heavy = load_robot(cfg.payload_spec)
    if heavy.spec.payload is None:
        raise InvalidConfig(f"{cfg.payload_spec} has no payload")
    robots = {"none": load_robot(cfg.robot), f"{heavy.spec.payload.mass:g} kg": heavy}
    surrogates = {p: _cone_surrogate(robots[p], path, cfg.cone) if path else None
                  for p, path in zip(robots, cfg.cone_checkpoints)}  # fmt: skip
    records = []
    jobs = [(p, name, task) for p in robots for name, task in instances(cfg)]
    for payload, name, task in tqdm(jobs, desc="chapter 3", unit="instance", disable=not progress):
        robot = robots[payload]
        try:
            torque = plan(robot, task, "torque", options=options)
        except PlanFailed as exc:
            records.append(_record(payload, name, "g_A", "torque", status=exc.result.status))
            continue
        runs = list(OBJECTIVES.items()) + ([("g_F", "suf-surrogate")] if surrogates[payload] else [])
        for label, objective in runs:
            own = surrogates[payload] if label == "g_F" else None
            try:
                r = torque.final
                if objective != "torque":
                    configured = ConfiguredObjective(objective, surrogate=own)
                    r = plan(robot, task, configured, start_from=torque, options=options).final
                records.append(_record(payload, name, label, objective, **_judge(robot, r, cfg.cone)))
            except PlanFailed as exc:
                failed = {"status": exc.result.status, "iterations": exc.result.iterations,
                          "ipopt_time": exc.result.wall_time}  # fmt: skip
                records.append(_record(payload, name, label, objective, **failed))
    return {"config": {**dataclasses.asdict(cfg), "cone": cfg.cone.as_dict()}, "records": records,
            "no_g_F": [p for p in robots if surrogates[p] is None],
            "machine": run_conditions()}  # fmt: skip


SOLVED = ("Solve_Succeeded", "Solved_To_Acceptable_Level")


def summarise(result: dict) -> list[dict]:
    """Per payload and objective: mean over the solved instances, and the thesis' g_E − g_D."""
    rows = []
    for payload in dict.fromkeys(r["payload"] for r in result["records"]):
        group = [r for r in result["records"] if r["payload"] == payload]
        for label in dict.fromkeys(r["label"] for r in group):
            ok = [r for r in group if r["label"] == label and r["status"] in SOLVED]
            row = {
                "payload": payload,
                "label": label,
                "objective": group[[r["label"] for r in group].index(label)]["objective"],
                "solved": f"{len(ok)}/{sum(r['label'] == label for r in group)}",
            }
            for key in (
                "ipopt_time",
                "iterations",
                "torque_expenditure",
                "suf_mean",
                "suf_min",
                "true_mean",
                "true_min",
                "cone_volume_mean",
                "true_failed_knots",
            ):
                row[key] = float(np.mean([r[key] for r in ok])) if ok else float("nan")
            rows.append(row)
        by = {(r["instance"], r["label"]): r for r in group if r["status"] in SOLVED}
        gaps = [
            by[(i, "g_E")]["suf_mean"] - by[(i, "g_D")]["suf_mean"]
            for i in dict.fromkeys(r["instance"] for r in group)
            if (i, "g_E") in by and (i, "g_D") in by
        ]
        volumes = {}
        for (i, label), r in by.items():
            volumes.setdefault(i, {})[label] = r["cone_volume_mean"]
        for row in rows:
            if row["payload"] == payload:
                row["largest_cone_volume"] = sum(
                    1 for v in volumes.values() if row["label"] in v and v[row["label"]] >= max(v.values())
                )
                row["instances"] = len(volumes)
        torque_time = next(r["ipopt_time"] for r in rows if r["payload"] == payload and r["label"] == "g_A")
        for r in rows:
            if r["payload"] == payload:
                r["time_vs_torque"] = r["ipopt_time"] / torque_time
                r["gE_minus_gD"] = (float(np.mean(gaps)), float(np.std(gaps)), len(gaps))
    return rows


HEADER = ("payload", "objective", "name", "solved", "IPOPT time [s]", "× torque time", "iterations",
          "torque expenditure [N²m²]", "affine SUF mean [N]", "affine SUF min [N]", "ρ* mean [N]",
          "ρ* min [N]", "ρ* failed knots", "cone volume mean [N³]", "largest cone volume")  # fmt: skip


def tables(result: dict) -> str:
    """Markdown report."""
    rows = summarise(result)
    body = [
        (r["payload"], r["label"], r["objective"], r["solved"], r["ipopt_time"], f"{r['time_vs_torque']:.2f}",
         r["iterations"], r["torque_expenditure"], r["suf_mean"], r["suf_min"], r["true_mean"], r["true_min"],
         r["true_failed_knots"], r["cone_volume_mean"], f"{r['largest_cone_volume']}/{r['instances']}")
        for r in rows
    ]  # fmt: skip
    cfg = result["config"]
    gaps = {r["payload"]: r["gE_minus_gD"] for r in rows}
    cone = cfg["cone"]
    text = (
        f"{cfg['robot']}, 1 s, {cfg['knots']} knots: the fixed arm-line instance and {cfg['random_pairs']} "
        f"random target pairs (stream {CHAPTER3_STREAM}), without and with the payload of "
        f"{cfg['payload_spec']}. Means over the solved instances; every objective warm-starts from the same "
        "torque plan; g_F plans with the learned cone-volume surrogate (suf-surrogate, target cone). "
        "'largest cone volume': instances where this objective's mean exact cone volume is the largest. "
        "Torque expenditure = Σ τᵀτ/(M−1). ρ* means are over the knots where its certified solve converged "
        "('ρ* failed knots': mean count of the others). SUF, ρ* and the cone volume vol(P′ ∩ C) are exact, "
        "at every knot "
        f"after the solve; C: axis {cone['axis']}, half-angle {cone['half_angle_deg']:g}°, {cone['faces']} "
        f"faces. Machine: {result['machine']}.\n\n"
        + markdown_table(HEADER, body)
        + "\n\ng_E − g_D (affine SUF mean, mean ± std over instances, as the thesis reports): "
        + "; ".join(f"{p}: {m:+.2f} ± {s:.2f} N ({n} instances)" for p, (m, s, n) in gaps.items())
        + ".\n"
    )
    if result.get("no_g_F"):
        text += f"\nNo g_F row for payload {', '.join(result['no_g_F'])}: no cone checkpoint was given.\n"
    return text


_STYLES = {"g_A": ("o", "-", 9), "g_B": ("v", "--", 6), "g_C": ("s", "-.", 6), "g_D": ("x", ":", 7),
           "g_E": ("^", "-", 6), "g_F": ("D", "--", 5)}  # fmt: skip
"""Marker, line style and marker size per objective: g_A's large hollow circles stay visible under g_D."""


def plot_profiles(result: dict, path: Path) -> Path:
    """SUF over time on the fixed instance for every objective, one panel per payload (thesis Figure 12)."""
    plt = pyplot()
    payloads = list(dict.fromkeys(r["payload"] for r in result["records"]))
    fig, axes = plt.subplots(1, len(payloads), figsize=(5.2 * len(payloads), 4.2), dpi=130, sharey=True,
                             squeeze=False, layout="constrained")  # fmt: skip
    for ax, payload in zip(axes[0], payloads):
        for r in result["records"]:
            if r["payload"] != payload or r["instance"] != "fixed" or "suf_profile" not in r:
                continue
            marker, line, size = _STYLES.get(r["label"], (".", "-", 6))
            i = list(_STYLES).index(r["label"]) if r["label"] in _STYLES else len(_STYLES)
            hollow = {"markerfacecolor": "none"} if marker in "os^vD" else {}
            ax.plot(r["time"], r["suf_profile"], marker=marker, linestyle=line, ms=size, color=f"C{i}",
                    label=f"{r['label']} {r['objective']}", **hollow)  # fmt: skip
        ax.set_title(f"payload: {payload}")
        ax.set_xlabel("time [s]")
        ax.grid(alpha=0.3)
    axes[0, 0].set_ylabel("exact affine SUF [N]")
    legend_below(fig, axes[0], ncol=3)
    save_figure(fig, path)
    plt.close(fig)
    return path


def write_chapter3(result: dict, out: Path) -> None:
    """Write ``out`` (Markdown), its ``.json`` and its ``.png``."""
    write_report(out, "The thesis' chapter-3 comparison (`suf bench chapter3`)", tables(result),
                 {**result, "summary": summarise(result)},
                 figures={".png": lambda path: plot_profiles(result, path)})  # fmt: skip


def run(args: Namespace) -> str:
    """``suf bench chapter3``: every objective on every instance, written to ``--out``; returns the report."""
    checkpoints = tuple(None if c == "none" else c for c in args.cone_checkpoint)
    cfg = Chapter3Config(
        payload_spec=args.payload_spec, random_pairs=args.pairs, cone_checkpoints=checkpoints
    )
    result = run_chapter3(cfg, progress=not args.quiet)
    write_chapter3(result, Path(args.out))
    return tables(result)
