"""``suf bench compare``'s report: per robot, task and objective means, and the Markdown and JSON it writes.

:func:`summarise` turns :func:`bench.compare.run_compare`'s records into rows; :func:`tables`
(the affine report) and :func:`true_tables` (the ρ* report, ``--target true``) print them.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from bench.compare import EXACT_RHO_STAR_PLANNERS, objective_labels
from bench.report import write_report
from datagen.instances import COMPARE_STREAM
from trajopt.defaults import DEFAULTS
from trajopt.measures import PRIMARY, get_target
from trajopt.reports.tables import markdown_table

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
    if get_target(result["config"].get("target", PRIMARY)).of_rho_star:
        title, body = "Planning for the true SUF ρ* (`suf bench compare --target true`)", true_tables(result)
    else:
        title, body = "Surrogate vs exact bilevel formulation (`suf bench compare`)", tables(result)
    write_report(out, title, body, {**result, "summary": summarise(result)})
