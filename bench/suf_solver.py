"""``suf bench suf``: time the affine-SUF solver on random stances (one core)."""

from __future__ import annotations

import time
from argparse import Namespace
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from bench.machine import run_conditions
from bench.report import write_report
from trajopt.model.robots import Robot
from trajopt.model.stances import StanceSamplerConfig, sample_stances
from trajopt.reports.tables import markdown_table
from trajopt.suf.affine import SufBatchSolver


@dataclass(frozen=True)
class SufBenchResult:
    """Measured numbers of one benchmark run."""

    robot: str
    states: int
    seed: int
    median_clarabel_ms: float
    median_wall_ms: float
    p90_wall_ms: float
    median_cold_ms: float
    batch_states_per_s: float
    batch_states_per_s_all: tuple[float, ...]
    median_iterations: float
    statuses: dict

    def table(self) -> str:
        """Markdown table of the result."""
        rows = [
            ("robot", self.robot),
            (f"states (random stances, seed {self.seed})", self.states),
            ("median Clarabel solve time per state [ms]", self.median_clarabel_ms),
            ("median wall time per state, batch solver [ms]", self.median_wall_ms),
            ("90th percentile wall time per state, batch solver [ms]", self.p90_wall_ms),
            ("median wall time per state, cold affine_suf() [ms]", self.median_cold_ms),
            ("batch throughput [states/s, one core], best pass", self.batch_states_per_s),
            (
                "throughput of each pass [states/s]",
                ", ".join(f"{v:.0f}" for v in self.batch_states_per_s_all),
            ),
            ("median interior-point iterations", self.median_iterations),
            ("statuses", ", ".join(f"{k}: {v}" for k, v in sorted(self.statuses.items()))),
            ("machine", run_conditions()),
        ]
        return markdown_table(("metric", "value"), rows)


def bench_suf(
    robot: Robot, n_states: int = 1000, seed: int = 0, n_cold: int = 100, repeats: int = 3
) -> SufBenchResult:
    """Sample ``n_states`` stances, then time the batch solver and cold single solves.

    The batch pass runs ``repeats`` times; per-state numbers come from the fastest pass,
    since on a shared machine the slower passes measure the neighbours.
    """
    sampled, _ = sample_stances(robot, n_states, np.random.default_rng(seed), StanceSamplerConfig())
    states = [s.state for s in sampled]
    solver = SufBatchSolver(robot)
    solver.solve(states[0])  # build the solver once, outside the timing
    passes = []
    for _ in range(repeats):
        start = time.perf_counter()
        results = solver.solve_many(states, progress=True)
        passes.append((time.perf_counter() - start, results))
    elapsed, results = min(passes, key=lambda p: p[0])
    cold = []
    for state in states[:n_cold]:
        t0 = time.perf_counter()
        SufBatchSolver(robot).solve(state)
        cold.append(time.perf_counter() - t0)
    wall = np.array([r.wall_time for r in results]) * 1e3
    return SufBenchResult(
        robot=robot.name,
        states=len(states),
        seed=seed,
        median_clarabel_ms=float(np.median([r.solve_time for r in results]) * 1e3),
        median_wall_ms=float(np.median(wall)),
        p90_wall_ms=float(np.percentile(wall, 90)),
        median_cold_ms=float(np.median(cold) * 1e3),
        batch_states_per_s=len(states) / elapsed,
        batch_states_per_s_all=tuple(len(states) / p[0] for p in passes),
        median_iterations=float(np.median([r.iterations for r in results])),
        statuses=dict(Counter(r.status for r in results)),
    )


def write_bench(result: SufBenchResult, out: Path) -> None:
    """Write ``out`` (Markdown) and the same numbers as JSON beside it."""
    write_report(out, "SUF solver benchmark", result.table() + "\n", result.__dict__)


def run(args: Namespace) -> str:
    """``suf bench suf``: time the solver on ``--robot``'s stances, write ``--out``; returns the table."""
    from trajopt.model.robots import load_robot

    result = bench_suf(load_robot(args.robot), args.states, args.seed, repeats=args.repeats)
    write_bench(result, Path(args.out))
    return result.table()
