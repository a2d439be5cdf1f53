"""``suf bench speed``: set-up, evaluation and whole chains of the per-knot functions (DESIGN §4.3).

For each objective and knot count, one plan of the task's chain per evaluation, all in this
run: ``expanded`` (the whole NLP expanded to SX and differentiated by ``nlpsol``: the
formulation before per-knot functions), ``virtual-machine`` (the per-knot functions in
CasADi's SX virtual machine) and ``compiled`` from a warm cache. The cold-cache rows plan the
first mesh again into an empty cache, compile included (``wait``). ``same answers``: the
objective's solve restarted from one start for 5 iterations under each evaluation, and the
largest difference of the iterates; and the exact SUF mean of each final plan.
"""

from __future__ import annotations

import tempfile
from argparse import Namespace
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
from tqdm import tqdm

from bench.report import write_report
from surrogate.errors import PlanFailed
from trajopt.model.robots import load_robot
from trajopt.reports.tables import markdown_table
from trajopt.transcription.chain import plan
from trajopt.transcription.initial_guess import warm_start
from trajopt.transcription.judge import judge_result
from trajopt.transcription.knots.store import KnotFunctions
from trajopt.transcription.objectives.configured import ConfiguredObjective
from trajopt.transcription.problem import build_problem
from trajopt.transcription.solve import SolveOptions, solve
from trajopt.transcription.surrogate_binding import load_surrogate
from trajopt.transcription.tasks import get_task

EVALUATIONS = ("expanded", "virtual-machine", "compiled")
EVALUATION_TIMERS = (
    "t_wall_nlp_f",
    "t_wall_nlp_g",
    "t_wall_nlp_grad_f",
    "t_wall_nlp_jac_g",
    "t_wall_nlp_hess_l",
)


@dataclass(frozen=True)
class SpeedRow:
    """One plan: its chain's set-up and IPOPT seconds, and the objective's solve per iteration."""

    objective: str
    knots: int
    evaluation: str
    cache: str
    status: str
    setup: float
    """Set-up seconds of every solve of the chain (build, compile when cold, ``nlpsol``)."""
    setup_per_solve: float
    iterations: int
    evaluation_per_iteration: float
    """Seconds in CasADi's function evaluations per iteration of the objective's solve."""
    ipopt_per_iteration: float
    """The rest of that solve's seconds per iteration (IPOPT and MUMPS)."""
    chain: float
    """Seconds of the whole ``plan`` call."""
    suf_mean: float
    """Exact affine SUF mean [N] of the final plan (the judge's)."""


def _configured(objective: str, surrogate) -> ConfiguredObjective:
    return ConfiguredObjective(objective, surrogate=surrogate if objective == "suf-surrogate" else None)


def _row(objective, knots, evaluation, cache, chain, robot) -> SpeedRow:
    final = chain.final
    evals = sum(final.timings.get(k, 0.0) for k in EVALUATION_TIMERS)
    n = max(final.iterations, 1)
    setup = sum(r.setup_time for r in chain.steps)
    suf_mean = judge_result(final, rho_star=False).affine_stats["mean"]
    return SpeedRow(
        objective,
        knots,
        evaluation,
        cache,
        final.status,
        setup,
        setup / len(chain.steps),
        final.iterations,
        evals / n,
        (final.wall_time - evals) / n,
        chain.wall_time,
        float(suf_mean),
    )


def _plan(robot, task, configured, knots, functions):
    try:
        return plan(robot, task, configured, mesh=knots, functions=functions)
    except PlanFailed as exc:  # keep the failed solve's times
        raise RuntimeError(f"{configured.name} at {knots} knots failed: {exc}") from exc


def iterate_difference(robot, task, configured, knots, start, cache: Path) -> dict[str, float]:
    """Largest |x_5 − x_5(virtual machine)| of the objective's solve from ``start``, per evaluation."""
    iterates = {}
    for evaluation in EVALUATIONS:
        functions = KnotFunctions.for_robot(robot, evaluation, cache, compile_mode="wait")
        problem = build_problem(robot, task, configured, knots, functions=functions)
        x0 = warm_start(problem, start)
        iterates[evaluation] = solve(problem, SolveOptions(max_iter=5), x0).x
    ref = iterates["virtual-machine"]
    return {e: float(np.abs(x - ref).max() / (1 + np.abs(ref).max())) for e, x in iterates.items()}


def bench_speed(robot_name: str, task_name: str, objectives, knots, progress=True) -> tuple[list, list]:
    """Every row, and the iterate checks (objective, knots, differences)."""
    robot, task = load_robot(robot_name), get_task(task_name)
    surrogate = load_surrogate(robot, f"checkpoints/{robot.name}") if "suf-surrogate" in objectives else None
    rows, checks = [], []
    with tempfile.TemporaryDirectory(prefix="suf-bench-speed-") as tmp:
        warm = Path(tmp) / "warm"
        jobs = [(o, m) for o in objectives for m in knots]
        for objective, m in tqdm(jobs, desc="speed", unit="case", disable=not progress):
            configured = _configured(objective, surrogate)
            if m == knots[0]:
                cold = KnotFunctions.for_robot(robot, "compiled", Path(tmp) / f"cold-{objective}", "wait")
                rows.append(
                    _row(objective, m, "compiled", "cold", _plan(robot, task, configured, m, cold), robot)
                )
                KnotFunctions.for_robot(robot, "compiled", warm, "wait")  # the warm cache is filled below
            chains = {}
            for evaluation in EVALUATIONS:
                functions = KnotFunctions.for_robot(robot, evaluation, warm, "wait")
                if evaluation == "compiled":  # fill the warm cache first: the row is a warm plan
                    _plan(robot, task, configured, m, functions)
                    functions = KnotFunctions.for_robot(robot, evaluation, warm, "wait")
                chains[evaluation] = _plan(robot, task, configured, m, functions)
                cache = "warm" if evaluation == "compiled" else "-"
                rows.append(_row(objective, m, evaluation, cache, chains[evaluation], robot))
            start = chains["virtual-machine"].steps[-2] if len(chains["virtual-machine"].steps) > 1 else None
            if start is not None:
                checks.append((objective, m, iterate_difference(robot, task, configured, m, start, warm)))
    return rows, checks


def _ratio(before: float, after: float) -> str:
    return f"{before / after:.1f}×" if after > 0 else "-"


HEADER = ("objective", "knots", "evaluation", "cache", "status", "set-up, chain [s]",
          "set-up per solve [s]", "iterations", "eval / iter [ms]", "IPOPT own / iter [ms]", "chain [s]",
          "exact SUF mean [N]")  # fmt: skip
RATIO_HEADER = ("objective", "knots", "set-up per solve: expanded / compiled", "eval: VM / compiled",
                "eval: expanded / compiled", "chain: expanded / compiled")  # fmt: skip


def _cells(r: SpeedRow) -> tuple:
    return (r.objective, r.knots, r.evaluation, r.cache, r.status, f"{r.setup:.2f}",
            f"{r.setup_per_solve:.2f}", r.iterations, f"{1e3 * r.evaluation_per_iteration:.1f}",
            f"{1e3 * r.ipopt_per_iteration:.1f}", f"{r.chain:.2f}", f"{r.suf_mean:.4f}")  # fmt: skip


def _ratios(rows: list[SpeedRow]) -> list[tuple]:
    """Per warm compiled row: set-up, evaluation and chain against ``expanded``, evaluation against the VM."""
    by = {(r.objective, r.knots, r.evaluation, r.cache): r for r in rows}
    out = []
    for (objective, knots, evaluation, cache), r in by.items():
        if (evaluation, cache) != ("compiled", "warm"):
            continue
        before, vm = by[(objective, knots, "expanded", "-")], by[(objective, knots, "virtual-machine", "-")]
        out.append((objective, knots, _ratio(before.setup_per_solve, r.setup_per_solve),
                    _ratio(vm.evaluation_per_iteration, r.evaluation_per_iteration),
                    _ratio(before.evaluation_per_iteration, r.evaluation_per_iteration),
                    _ratio(before.chain, r.chain)))  # fmt: skip
    return out


def tables(rows: list[SpeedRow], checks: list) -> str:
    """The Markdown: every row, the ratios against ``expanded``, and the iterate checks."""
    check_rows = [(o, m, *(f"{d[e]:.1e}" for e in EVALUATIONS)) for o, m, d in checks]
    check_header = ("objective", "knots", *(f"5th iterate vs VM: {e}" for e in EVALUATIONS))
    return (markdown_table(HEADER, [_cells(r) for r in rows]) + "\n\n## Ratios (compiled, warm cache)\n\n"
            + markdown_table(RATIO_HEADER, _ratios(rows)) + "\n\n## Same answers: the objective's 5th IPOPT "
            "iterate from one start, max |Δx| / (1 + max |x|)\n\n" + markdown_table(check_header, check_rows)
            + "\n")  # fmt: skip


def run(args: Namespace) -> str:
    """``suf bench speed``: every objective on every ``--knots``; returns the Markdown."""
    rows, checks = bench_speed(
        args.robot, args.task, tuple(args.objectives), tuple(args.knots), progress=not args.quiet
    )
    data = {"rows": [asdict(r) for r in rows], "checks": [list(c) for c in checks]}
    title = f"Per-knot functions: set-up and evaluation ({args.robot}, {args.task})"
    return write_report(Path(args.out), title, tables(rows, checks), data, stamp=True)
