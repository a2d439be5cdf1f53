"""``suf bench surrogate-speed``: the learned planner's forms against torque and the exact planner.

For each case (robot, task) and knot count it solves feasible → torque once, then
warm-starts ``suf-exact`` and ``suf-surrogate`` in each form (reduced, lifted) from the
torque solution, and reports set-up, iterations, IPOPT time, time per iteration, the
share of IPOPT's time outside function evaluations (its linear algebra, mostly), the exact
SUF mean (judged after the solve, DESIGN §4) and the ratio to ``suf-exact``. One run, one
machine: compare the ratios within the table.
"""

from __future__ import annotations

import time
from argparse import Namespace
from dataclasses import asdict, dataclass
from pathlib import Path

from tqdm import tqdm

from bench.report import write_report
from surrogate.errors import PlanFailed
from trajopt.model.robots import load_robot
from trajopt.reports.tables import markdown_table
from trajopt.transcription.chain import plan
from trajopt.transcription.judge import judge_result
from trajopt.transcription.objectives.configured import SURROGATE_FORMS, ConfiguredObjective
from trajopt.transcription.solve import SolveOptions, TrajOptResult
from trajopt.transcription.surrogate_binding import load_surrogate
from trajopt.transcription.tasks import get_task

CASES = (("anymal_kinova", "pick-place"), ("anymal_kinova", "hand-wheel"), ("panda", "arm-line"))


@dataclass(frozen=True)
class SpeedRow:
    """One solve of the benchmark."""

    robot: str
    task: str
    knots: int
    objective: str
    status: str
    setup_time: float
    iterations: int
    ipopt_time: float
    per_iteration: float
    internal_share: float
    """Share of IPOPT's wall time not spent evaluating the NLP's functions."""
    chain_time: float
    """Wall clock of the whole chain: set-up and IPOPT of feasible, torque and this solve."""
    suf_mean: float


def _row(robot, task, knots, objective, result: TrajOptResult, base: float) -> SpeedRow:
    t = result.timings
    evals = sum(v for k, v in t.items() if k.startswith("t_wall_nlp_"))
    total = t.get("t_wall_total", result.wall_time)
    suf = judge_result(result, rho_star=False).affine_stats["mean"] if result.success else float("nan")
    return SpeedRow(
        robot,
        task,
        knots,
        objective,
        result.status,
        result.setup_time,
        result.iterations,
        result.wall_time,
        result.time_per_iteration,
        1 - evals / total if total > 0 else float("nan"),
        base + result.setup_time + result.wall_time,
        suf,
    )


def bench_surrogate_speed(
    knots=(11, 21, 41), forms=SURROGATE_FORMS, cases=CASES, progress=True
) -> list[SpeedRow]:
    """Every row of the benchmark (a failed solve keeps its status and times)."""
    options = SolveOptions()
    rows: list[SpeedRow] = []
    jobs = [(r, t, m) for r, t in cases for m in knots]
    surrogates = {r: load_surrogate(load_robot(r), f"checkpoints/{r}") for r in {c[0] for c in cases}}
    for robot_name, task_name, m in tqdm(jobs, desc="surrogate-speed", unit="case", disable=not progress):
        robot, task = load_robot(robot_name), get_task(task_name)
        start = time.perf_counter()
        chain = plan(robot, task, "torque", mesh=m, options=options)
        torque = chain.final
        base = time.perf_counter() - start - torque.setup_time - torque.wall_time
        rows.append(_row(robot_name, task_name, m, "torque", torque, base))
        runs = [("suf-exact", None, "reduced")] + [
            (f"suf-surrogate ({f})", surrogates[robot_name], f) for f in forms
        ]
        for label, surrogate, form in runs:
            objective = "suf-exact" if surrogate is None else "suf-surrogate"
            try:
                configured = ConfiguredObjective(objective, surrogate=surrogate, form=form)
                result = plan(robot, task, configured, mesh=m, start_from=chain, options=options).final
            except PlanFailed as exc:
                result = exc.result
            rows.append(
                _row(robot_name, task_name, m, label, result, base + torque.setup_time + torque.wall_time)
            )
    return rows


def _verdict(ok: bool) -> str:
    return "met" if ok else "missed"


def _ratio(a: float, b: float) -> str:
    return f"{a / b:.2f}" if b > 0 else "-"


HEADER = ("robot", "task", "knots", "objective", "status", "set-up [s]", "iterations", "IPOPT [s]",
          "per iteration [ms]", "IPOPT internal share", "chain [s]", "exact SUF mean [N]",
          "IPOPT × suf-exact")  # fmt: skip
CHECKS_HEADER = ("robot", "task", "knots", "set-up ≤ torque + 1 s", "IPOPT ≤ suf-exact",
                 "per iteration ≤ 1.5 × torque", "chain ≤ 0.8 × suf-exact chain")  # fmt: skip
GROWTH_HEADER = ("robot", "task", "knots", "reduced surrogate", "torque", "no faster than torque")
REDUCED = "suf-surrogate (reduced)"


def _every_solve(rows: list[SpeedRow], by: dict) -> list[tuple]:
    """One table row per solve, with its IPOPT time over suf-exact's on the same case and mesh."""
    body = []
    for r in rows:
        exact = by.get((r.robot, r.task, r.knots, "suf-exact"))
        body.append((r.robot, r.task, r.knots, r.objective, r.status, r.setup_time, r.iterations,
                     r.ipopt_time, 1e3 * r.per_iteration, f"{100 * r.internal_share:.0f} %", r.chain_time,
                     r.suf_mean, _ratio(r.ipopt_time, exact.ipopt_time) if exact else "-"))  # fmt: skip
    return body


def _checks(by: dict) -> list[tuple]:
    """Per case and mesh, the reduced form's targets against torque and suf-exact: met or missed."""
    checks = []
    for (robot, task, m, objective), r in by.items():
        if objective != REDUCED:
            continue
        torque, exact = by[(robot, task, m, "torque")], by[(robot, task, m, "suf-exact")]
        chain = f"{r.chain_time / exact.chain_time:.2f} ({_verdict(r.chain_time <= 0.8 * exact.chain_time)})"
        checks.append((robot, task, m, _verdict(r.setup_time <= torque.setup_time + 1),
                       _verdict(r.ipopt_time <= exact.ipopt_time),
                       _verdict(r.per_iteration <= 1.5 * torque.per_iteration), chain))  # fmt: skip
    return checks


def _growth(rows: list[SpeedRow], by: dict) -> list[tuple]:
    """Per case, IPOPT time on the finest mesh over the coarsest: reduced surrogate against torque."""
    growth = []
    for robot, task in {(r.robot, r.task) for r in rows}:
        ms = sorted({r.knots for r in rows if (r.robot, r.task) == (robot, task)})
        if len(ms) < 2:
            continue
        lo, hi = ms[0], ms[-1]
        red = by.get((robot, task, hi, REDUCED)), by.get((robot, task, lo, REDUCED))
        tq = by[(robot, task, hi, "torque")], by[(robot, task, lo, "torque")]
        if all(red):
            g_red, g_tq = red[0].ipopt_time / red[1].ipopt_time, tq[0].ipopt_time / tq[1].ipopt_time
            growth.append((robot, task, f"{lo} → {hi}", f"{g_red:.1f}×", f"{g_tq:.1f}×",
                           _verdict(g_red <= g_tq)))  # fmt: skip
    return sorted(growth)


def tables(rows: list[SpeedRow]) -> str:
    """Markdown report: every row, then the targets of the reduced form."""
    by = {(r.robot, r.task, r.knots, r.objective): r for r in rows}
    text = [
        "# Surrogate planner speed (`suf bench surrogate-speed`)\n",
        "Every solve is warm-started from the same torque solution; the exact SUF is judged after it. "
        "'IPOPT internal share': IPOPT's wall time outside the NLP's function evaluations (linear algebra, "
        "mostly). 'chain': set-up and IPOPT of feasible, torque and the solve.\n",
        markdown_table(HEADER, _every_solve(rows, by)),
        "\n## Targets of the reduced form\n",
        markdown_table(CHECKS_HEADER, _checks(by)),
        "\n## Growth of IPOPT time with the knots\n",
        markdown_table(GROWTH_HEADER, _growth(rows, by)),
    ]
    return "\n".join(text) + "\n"


def write_surrogate_speed(rows: list[SpeedRow], out: Path) -> str:
    """Write the Markdown and its JSON beside it; returns the Markdown."""
    return write_report(out, None, tables(rows), [asdict(r) for r in rows], stamp=True)


def run(args: Namespace) -> str:
    """``suf bench surrogate-speed``: every case on ``--knots`` and ``--forms``; returns the Markdown."""
    rows = bench_surrogate_speed(tuple(args.knots), tuple(args.forms), progress=not args.quiet)
    return write_surrogate_speed(rows, Path(args.out))
