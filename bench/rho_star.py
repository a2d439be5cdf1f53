"""``suf bench true-suf``: LPs and time of the certified true SUF ρ* (DESIGN §3.2) on random stances."""

from __future__ import annotations

from argparse import Namespace
from collections import Counter
from pathlib import Path

import numpy as np
from tqdm import tqdm

from bench.machine import run_conditions
from bench.report import write_report
from trajopt.defaults import DEFAULTS
from trajopt.model.robots import Robot
from trajopt.model.stances import StanceSamplerConfig, sample_stances
from trajopt.reports.tables import markdown_table
from trajopt.suf.affine import SufBatchSolver
from trajopt.suf.rho_star import true_suf_of_state


def bench_true_suf(
    robot: Robot, n_states: int = 500, seed: int = 0, tol: float = DEFAULTS.rho_star_tol
) -> dict:
    """ρ* of ``n_states`` random stances (a quarter with a lifted foot): LPs, ms, gap to the affine."""
    sampler = StanceSamplerConfig(lifted_fraction=0.25)
    sampled, _ = sample_stances(robot, n_states, np.random.default_rng(seed), sampler)
    solver = SufBatchSolver(robot)
    lps, ms, gap, status = [], [], [], Counter()
    for drawn in tqdm(sampled, desc="ρ*", unit="state"):
        res = true_suf_of_state(robot, drawn.state, tol)
        status[res.status] += 1
        if res.ok:
            lps.append(res.lps)
            ms.append(1e3 * res.wall_time)
            affine = solver.solve(drawn.state).rho
            gap.append(100 * (res.lower - affine) / res.lower if res.lower > 0 else np.nan)
    machine = run_conditions()
    return {
        "robot": robot.name, "states": len(sampled), "seed": seed, "tol [N]": tol, "statuses": dict(status),
        "LPs median": float(np.median(lps)), "LPs p90": float(np.percentile(lps, 90)),
        "LPs max": int(max(lps)),
        "ms median": float(np.median(ms)), "ms p90": float(np.percentile(ms, 90)),
        "gap median %": float(np.nanmedian(gap)), "gap q10 %": float(np.nanpercentile(gap, 10)),
        "gap q90 %": float(np.nanpercentile(gap, 90)), "machine": machine + ", one thread",
    }  # fmt: skip


def write_bench_true(result: dict, out: Path) -> str:
    """Write the Markdown table and its JSON beside it; returns the table."""
    table = markdown_table(("metric", "value"), [(k, v) for k, v in result.items()])
    write_report(out, "True SUF ρ* benchmark (DESIGN §3.2)", table + "\n", result)
    return table


def run(args: Namespace) -> str:
    """``suf bench true-suf``: ρ* on ``--robot``'s random stances, written to ``--out``; returns the table."""
    from trajopt.model.robots import load_robot

    return write_bench_true(bench_true_suf(load_robot(args.robot), args.states, args.seed, args.tol),
                            Path(args.out))  # fmt: skip
