"""``suf bench vertex``: the vertex rule (DESIGN §3.4) against the affine SUF and the certified ρ*.

On random stances: how often ``ρ_vertex ≥ ρ_affine`` (not implied on a floating base), the
ratio ``ρ_vertex / ρ*`` against its guaranteed floor ``r/R``, and the LP time, per polytope.
"""

from __future__ import annotations

import time
from argparse import Namespace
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
from trajopt.suf.vertex import vertex_suf


def bench_vertex(robot: Robot, n_states: int = 200, seed: int = 0, directions=(12, 42, 162),
                 progress: bool = True) -> dict:  # fmt: skip
    """Per polytope: states solved, share with ρ_vertex ≥ affine, ρ_vertex/ρ* quantiles, ms per LP."""
    sampled, _ = sample_stances(
        robot, n_states, np.random.default_rng(seed), StanceSamplerConfig(lifted_fraction=0.25)
    )
    affine_solver = SufBatchSolver(robot)
    rows = {n: {"rho": [], "ms": []} for n in directions}
    affine, star = [], []
    for drawn in tqdm(sampled, desc="vertex rule", unit="state", disable=not progress):
        state = drawn.state
        a, s = (
            affine_solver.solve(state, explain=False),
            true_suf_of_state(robot, state, DEFAULTS.rho_star_tol),
        )
        results = {}
        for n in directions:
            start = time.perf_counter()
            results[n] = vertex_suf(robot, state, n)
            rows[n]["ms"].append(1e3 * (time.perf_counter() - start))
        if not (a.ok and s.ok and all(r.ok for r in results.values())) or s.lower <= 0:
            continue
        affine.append(a.rho)
        star.append(s.lower)
        for n in directions:
            rows[n]["rho"].append(results[n].rho)
    affine, star = np.array(affine), np.array(star)
    table = []
    for n in directions:
        rho = np.array(rows[n]["rho"])
        ratio = rho / star
        res = vertex_suf(robot, sampled[0].state, n)
        table.append({
            "directions": n, "R/r": res.ratio, "states compared": len(rho),
            "ρ_vertex ≥ affine": float(np.mean(rho >= affine - 1e-9)),
            "ρ_vertex / ρ* median": float(np.median(ratio)), "ρ_vertex / ρ* min": float(np.min(ratio)),
            "guaranteed floor r/R": 1.0 / res.ratio, "affine / ρ* median": float(np.median(affine / star)),
            "ms per LP median": float(np.median(rows[n]["ms"])),
        })  # fmt: skip
    machine = run_conditions()
    return {"robot": robot.name, "states": len(sampled), "seed": seed, "rows": table, "machine": machine}


def write_bench_vertex(result: dict, out: Path) -> str:
    """Write the Markdown table and its JSON beside it; returns the Markdown."""
    rows = result["rows"]
    header = tuple(rows[0])
    body = [tuple(r.values()) for r in rows]
    text = (
        f"{result['robot']}, "
        f"{result['states']} random stances (seed {result['seed']}, a quarter with a lifted foot), "
        f"{result['machine']}. ρ* is the certified lower bound (tolerance {DEFAULTS.rho_star_tol} N); "
        "'ρ_vertex ≥ affine' is the share of states where the vertex bound is at least the affine SUF, "
        "which is not implied on a floating base (ρ_vertex ≥ affine·r/R is).\n\n"
        + markdown_table(header, body) + "\n"
    )  # fmt: skip
    title = "Vertex rule vs affine SUF and ρ* (`suf bench vertex`, DESIGN §3.4)"
    return write_report(out, title, text, result)


def run(args: Namespace) -> str:
    """``suf bench vertex``: the vertex rule on ``--robot``'s random stances; returns the Markdown written."""
    from trajopt.model.robots import load_robot

    result = bench_vertex(load_robot(args.robot), args.states, args.seed, tuple(args.directions),
                          progress=not args.quiet)  # fmt: skip
    return write_bench_vertex(result, Path(args.out))
