"""``suf bench ablation``: which fidelity technique helps the learned planner, on held-out instances.

Each *variant* is a checkpoint with planning settings (members used, ``κ``, trust weight
``β``; DESIGN §7). On every held-out instance (stream :data:`~datagen.instances.COMPARE_STREAM`)
feasible → torque is solved once, suf-exact and every variant are warm-started from torque,
and every trajectory is judged by the exact affine SUF at every knot. Reported per task
and variant: the share of the exact planner's gain over torque, the network's error on its
own plans, the instances below torque, and IPOPT time.
"""

from __future__ import annotations

from argparse import Namespace
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
from tqdm import tqdm

from bench.report import write_report
from datagen.instances import COMPARE_STREAM, InstanceSamplerConfig, instance_rng, sample_instance
from surrogate.errors import InvalidConfig, PlanFailed
from trajopt.model.robots import load_robot
from trajopt.reports.tables import markdown_table
from trajopt.transcription.chain import plan
from trajopt.transcription.judge import judge_result
from trajopt.transcription.objectives.configured import ConfiguredObjective
from trajopt.transcription.solve import SolveOptions
from trajopt.transcription.surrogate_binding import load_surrogate

SOLVED = ("Solve_Succeeded", "Solved_To_Acceptable_Level")


@dataclass(frozen=True)
class Variant:
    """A checkpoint planned with given settings; None keeps the checkpoint's own."""

    label: str
    checkpoint: str
    members: int | None = None
    kappa: float | None = None
    trust_weight: float | None = None

    @classmethod
    def parse(cls, text: str) -> Variant:
        """``LABEL=PATH[,members=N][,kappa=K][,trust=B]`` (the label has no ``=``)."""
        label, sep, rest = text.partition("=")
        if not sep or not label or not rest:
            raise InvalidConfig(f"a variant is LABEL=PATH[,members=N][,kappa=K][,trust=B], got {text!r}")
        path, *options = rest.split(",")
        values: dict = {}
        names = {"members": ("members", int), "kappa": ("kappa", float), "trust": ("trust_weight", float)}
        for option in options:
            key, _, value = option.partition("=")
            if key not in names:
                raise InvalidConfig(f"unknown variant option {key!r} in {text!r}; use members, kappa, trust")
            field_name, kind = names[key]
            try:
                values[field_name] = kind(value)
            except ValueError:
                raise InvalidConfig(f"variant option {key}={value!r} is not a number") from None
        return cls(label, path, **values)


@dataclass
class AblationConfig:
    """What ``suf bench ablation`` runs."""

    robot: str
    tasks: tuple[str, ...]
    variants: list[Variant] = field(default_factory=list)
    instances: int = 5
    knots: int = 21


def run_ablation(cfg: AblationConfig, progress: bool = True) -> dict:
    """Records of torque, suf-exact and every variant on every held-out instance."""
    robot = load_robot(cfg.robot)
    surrogates = [load_surrogate(robot, v.checkpoint).with_planning(v.kappa, v.trust_weight, v.members)
                  for v in cfg.variants]  # fmt: skip
    options, records = SolveOptions(), []
    jobs = [(t, i) for t in cfg.tasks for i in range(cfg.instances)]
    for task_name, i in tqdm(jobs, desc="ablation", unit="instance", disable=not progress):
        task = sample_instance(robot, instance_rng(COMPARE_STREAM, i),
                               InstanceSamplerConfig(tasks=(task_name,), knots=(cfg.knots,)))  # fmt: skip
        try:
            torque = plan(robot, task, "torque", options=options)
        except PlanFailed:
            continue
        runs = [("torque", None, torque.final),
                ("suf-exact", None, _warm(robot, task, "suf-exact", torque, None))]  # fmt: skip
        for v, s in zip(cfg.variants, surrogates):
            runs.append((v.label, s, _warm(robot, task, "suf-surrogate", torque, s)))
        for label, surrogate, result in runs:
            rec = {"task": task_name, "instance": i, "variant": label, "status": result.status,
                   "ipopt_time": result.wall_time, "iterations": result.iterations}  # fmt: skip
            if result.status in SOLVED:
                j = judge_result(result, surrogate, rho_star=False)
                rec["suf_mean"] = j.affine_stats["mean"]
                if surrogate is not None:
                    rec["error_abs"] = float(np.nanmean(np.abs(j.prediction_error)))
            records.append(rec)
    return {"config": {**asdict(cfg), "variants": [asdict(v) for v in cfg.variants]}, "records": records}


def _warm(robot, task, objective: str, torque, surrogate):
    """The objective's solve warm-started from ``torque``; a failed one is kept with its status."""
    try:
        configured = ConfiguredObjective(objective, surrogate=surrogate)
        return plan(robot, task, configured, start_from=torque, options=SolveOptions()).final
    except PlanFailed as exc:
        return exc.result


def summarise(result: dict) -> list[dict]:
    """Per task and variant: share of the exact gain (instances all solved), error, below torque."""
    recs = [r for r in result["records"] if "suf_mean" in r]
    rows = []
    labels = ["suf-exact"] + [v["label"] for v in result["config"]["variants"]]
    for task in sorted({r["task"] for r in recs}):
        by = {(r["variant"], r["instance"]): r for r in recs if r["task"] == task}
        instances = sorted({i for (_, i) in by})
        common = [i for i in instances if all((lab, i) in by for lab in ["torque", *labels])]
        gain_exact = sum(by["suf-exact", i]["suf_mean"] - by["torque", i]["suf_mean"] for i in common)
        for lab in labels:
            mine = [by[lab, i] for i in instances if (lab, i) in by]
            gain = sum(by[lab, i]["suf_mean"] - by["torque", i]["suf_mean"] for i in common)
            rows.append({
                "task": task, "variant": lab, "solved": len(mine), "compared": len(common),
                "suf_mean": float(np.mean([by[lab, i]["suf_mean"] for i in common])) if common else np.nan,
                "share": gain / gain_exact if gain_exact > 0 else np.nan,
                "error_abs": float(np.mean([m["error_abs"] for m in mine])) if lab != "suf-exact" else np.nan,
                "below_torque": sum(by[lab, i]["suf_mean"] < by["torque", i]["suf_mean"] for i in common),
                "ipopt_time": float(np.mean([m["ipopt_time"] for m in mine])),
            })  # fmt: skip
    return rows


def tables(result: dict) -> str:
    """Markdown report."""
    cfg = result["config"]
    lines = [f"- `{v['label']}`: `{v['checkpoint']}`, members {v['members'] or 'all'}, "
             f"κ {v['kappa'] if v['kappa'] is not None else 'default'}, "
             f"β {v['trust_weight'] if v['trust_weight'] is not None else 'default'}"
             for v in cfg["variants"]]  # fmt: skip
    header = ("task", "variant", "solved", "compared", "exact SUF mean [N]", "share of exact gain",
              "mean abs(ρ̂ − ρ) on its plans [N]", "below torque", "IPOPT time [s]")  # fmt: skip
    body = [(r["task"], r["variant"], r["solved"], r["compared"], r["suf_mean"],
             f"{100 * r['share']:.0f} %" if np.isfinite(r["share"]) else "-", r["error_abs"],
             r["below_torque"], r["ipopt_time"]) for r in summarise(result)]  # fmt: skip
    return (
        f"{cfg['robot']}: {cfg['instances']} held-out instances per task (stream {COMPARE_STREAM}), "
        f"{cfg['knots']} knots; every variant warm-started from the same torque plan and judged by the "
        "exact affine SUF at every knot. Share of exact gain = Σ(variant − torque) / Σ(suf-exact − "
        "torque) over the instances every row solved.\n\n"
        + "\n".join(lines)
        + "\n\n"
        + markdown_table(header, body)
        + "\n"
    )


def write_ablation(result: dict, out: Path) -> str:
    """Write ``out`` (Markdown) and its JSON; returns the Markdown."""
    payload = {**result, "summary": summarise(result)}
    return write_report(out, "Fidelity ablation (`suf bench ablation`)", tables(result), payload, stamp=True)


def run(args: Namespace) -> str:
    """``suf bench ablation``: every ``--variant`` on the held-out instances; returns the Markdown written."""
    tasks = tuple(args.task) if args.task else InstanceSamplerConfig().task_names(load_robot(args.robot))
    variants = [Variant.parse(v) for v in args.variant]
    cfg = AblationConfig(args.robot, tasks, variants, args.instances, args.knots)
    return write_ablation(run_ablation(cfg, progress=not args.quiet), Path(args.out))
