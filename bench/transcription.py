"""``suf bench trajopt``: the transcription's growth with the horizon (DESIGN §4–5).

For every task, objective and knot count (default pick-place and hand-wheel; torque,
suf-exact and suf-surrogate; 11, 21, 41 and 81 knots) it runs the objective's warm-start
chain, and for the SUF objectives also the coarse-to-fine chain (DESIGN §4.2: the chain on
the coarsest mesh, then the objective alone on each finer one, warm-started by
interpolation). Per solve: IPOPT time, iterations, time per iteration, set-up, the exact
post-hoc SUF mean; per chain: the IPOPT time of all its solves. Growth exponents are
least-squares slopes of log(time) and log(iterations) against log(intervals) over the knot
counts run. It also times the Jacobians of the per-knot dynamics and SUF functions, and
compares inverse with forward dynamics at 21 knots.
"""

from __future__ import annotations

import time
from argparse import Namespace
from dataclasses import asdict, dataclass
from pathlib import Path

import casadi as ca
import numpy as np

from bench.report import write_report
from bench.transcription_plot import growth_png
from surrogate.errors import PlanFailed
from trajopt.model.robots import Robot
from trajopt.model.symbolic import SymbolicRobot
from trajopt.reports.tables import markdown_table
from trajopt.transcription.chain import plan
from trajopt.transcription.constraints.dynamics import dynamics_defect
from trajopt.transcription.constraints.suf import suf_constraints
from trajopt.transcription.judge import judge_result
from trajopt.transcription.objectives.configured import ConfiguredObjective
from trajopt.transcription.objectives.suf_exact import DEFAULT_CONE_FORM
from trajopt.transcription.solve import SolveOptions
from trajopt.transcription.tasks import get_task


@dataclass(frozen=True)
class SolveRow:
    """One solve of the benchmark."""

    knots: int
    objective: str
    dynamics: str
    status: str
    wall_time: float
    iterations: int
    time_per_iteration: float
    setup_time: float
    suf_mean: float
    task: str = "pick-place"
    mode: str = "chain"
    """``chain`` (the objective's warm-start chain at this mesh) or ``refine`` (coarse-to-fine)."""
    chain_time: float = float("nan")
    """IPOPT seconds of every solve that led to this one (its chain, or the coarse chain and levels)."""


def _time_call(fun: ca.Function, args: list[np.ndarray], repeats: int = 200) -> float:
    fun(*args)
    start = time.perf_counter()
    for _ in range(repeats):
        fun(*args)
    return (time.perf_counter() - start) / repeats


def jacobian_timings(robot: Robot, h: float = 0.1) -> dict[str, float]:
    """Seconds per evaluation of the Jacobian of the per-knot dynamics and SUF functions."""
    sym = SymbolicRobot(robot)
    contacts = robot.spec.contact_frames
    normals = np.tile([0.0, 0.0, 1.0], (len(contacts), 1))
    funcs = {
        "inverse dynamics defect": dynamics_defect(sym, contacts, h, "inverse"),
        "forward dynamics defect": dynamics_defect(sym, contacts, h, "forward"),
        "SUF constraints": suf_constraints(
            sym, contacts, normals, robot.spec.friction, robot.spec.ee_frame, DEFAULT_CONE_FORM
        ),
    }
    rng = np.random.default_rng(0)
    out = {}
    for name, fun in funcs.items():
        ins = [ca.SX.sym(f"x{i}", *fun.size_in(i)) for i in range(fun.n_in())]
        wrt = ca.vertcat(*[ca.vec(x) for x in ins])
        jac = ca.Function(f"jacobian_{fun.name()}", ins, [ca.jacobian(fun(*ins), wrt)])
        args = [rng.normal(size=fun.size_in(i)) for i in range(fun.n_in())]
        args[0] = robot.q_nominal.reshape(-1, 1)
        out[name] = _time_call(jac, args)
    return out


def _row(r, task: str, mode: str, dynamics: str, chain_time: float) -> SolveRow:
    check = judge_result(r, rho_star=False)
    return SolveRow(r.problem.knots, r.objective, dynamics, r.status, r.wall_time, r.iterations,
                    r.time_per_iteration, r.setup_time, check.affine_stats["mean"], task, mode,
                    chain_time)  # fmt: skip


def _failed(knots: int, objective: str, task: str, mode: str, exc: PlanFailed) -> SolveRow:
    r = exc.result
    return SolveRow(knots, objective, "inverse", r.status, r.wall_time, r.iterations, r.time_per_iteration,
                    r.setup_time, float("nan"), task, mode, float("nan"))  # fmt: skip


def refine_modes(knots: tuple[int, ...]) -> tuple[tuple[str, str, tuple[int, ...]], ...]:
    """The coarse-to-fine chains the benchmark runs: (mode name in the table, start, levels)."""
    modes = [("refine", "duals", knots), ("refine, restore", "restore", knots)]
    if len(knots) > 2:
        modes.append((f"refine from {knots[1]}", "duals", knots[1:]))
    return tuple(modes)


def bench_trajopt(robot: Robot, knots=(11, 21, 41, 81), tasks=("pick-place", "hand-wheel"),
                  objectives=("torque", "suf-exact", "suf-surrogate"), surrogate=None,
                  refine: bool = True, forward: bool = True, progress=None) -> dict:  # fmt: skip
    """Run the benchmark; returns rows, Jacobian timings and the growth exponents.

    ``suf-surrogate`` needs ``surrogate``; ``progress(text)`` is told what runs next. The levers
    are measured by :mod:`bench.levers`.
    """
    knots = tuple(sorted(knots))
    say = progress or (lambda text: None)
    options = SolveOptions()
    rows: list[SolveRow] = []
    for task_name in tasks:
        task = get_task(task_name)
        for objective in objectives:
            model = surrogate if objective == "suf-surrogate" else None
            configured = ConfiguredObjective(objective, surrogate=model)
            for m in knots:
                say(f"{task_name} {objective} {m} knots")
                try:
                    chain = plan(robot, task, configured, mesh=m, options=options)
                except PlanFailed as exc:
                    rows.append(_failed(m, objective, task_name, "chain", exc))
                    continue
                total = chain.ipopt_time
                rows += [_row(r, task_name, "chain", "inverse", total)
                         for r in chain.steps if r.objective == objective]  # fmt: skip
            if refine and objective != "torque" and len(knots) > 1:
                for mode, start, levels in refine_modes(knots):
                    say(f"{task_name} {objective} coarse-to-fine {levels}, start {start}")
                    try:
                        refined = plan(robot, task, configured, mesh=levels, refine_start=start,
                                       options=options)  # fmt: skip
                    except PlanFailed as exc:
                        rows.append(_failed(exc.result.problem.knots, objective, task_name, mode, exc))
                        continue
                    spent = 0.0
                    for r in refined.steps:
                        spent += r.wall_time
                        if any(r is level for level in refined.levels):
                            rows.append(_row(r, task_name, mode, "inverse", spent))
    if forward:
        say("forward dynamics, torque, 21 knots")
        task = get_task(tasks[0])
        rows += [_row(r, tasks[0], "chain", "forward", float("nan"))
                 for r in plan(robot, task, "torque", mesh=21, dynamics="forward",
                               options=options).steps]  # fmt: skip
    jacobians = jacobian_timings(robot, get_task(tasks[0]).step)
    return {"tasks": list(tasks), "robot": robot.name, "knots": list(knots), "rows": rows,
            "jacobians": jacobians, "growth": growth(rows)}  # fmt: skip


def growth(rows: list[SolveRow]) -> list[dict]:
    """Per task, objective and mode: log-log slopes of final-solve time, chain time and iterations."""
    out = []
    keys = sorted({(r.task, r.objective, r.mode) for r in rows if r.dynamics == "inverse"})
    for task, objective, mode in keys:
        sel = sorted((r for r in rows if (r.task, r.objective, r.mode, r.dynamics) == (task, objective, mode,
                      "inverse") and np.isfinite(r.suf_mean)), key=lambda r: r.knots)  # fmt: skip
        if len(sel) < 2:
            continue
        x = np.log([r.knots - 1 for r in sel])

        def slope(values, x=x):
            return float(np.polyfit(x, np.log(np.maximum(values, 1e-9)), 1)[0])

        first, last = sel[0], sel[-1]
        out.append({
            "task": task, "objective": objective, "mode": mode, "knots": f"{first.knots}–{last.knots}",
            "time exponent": slope([r.wall_time for r in sel]),
            "chain time exponent": slope([r.chain_time for r in sel]),
            "iteration exponent": slope([r.iterations for r in sel]),
            "per-iteration exponent": slope([r.time_per_iteration for r in sel]),
            "chain time ratio": last.chain_time / first.chain_time,
            "iteration ratio": last.iterations / first.iterations,
        })  # fmt: skip
    return out


GROWTH_HEADER = ("task", "objective", "mode", "knots", "chain time exponent", "final-solve time exponent",
                 "iteration exponent", "per-iteration exponent", "chain time ratio",
                 "iteration ratio")  # fmt: skip


def tables(result: dict) -> str:
    """Markdown report of :func:`bench_trajopt`."""
    rows = result["rows"]
    main = [r for r in rows if r.dynamics == "inverse"]
    header = ("task", "objective", "mode", "knots", "status", "IPOPT time [s]", "chain time [s]",
              "iterations", "time/iteration [ms]", "set-up [s]", "exact SUF mean [N]")  # fmt: skip
    body = [(r.task, r.objective, r.mode, r.knots, r.status, r.wall_time, r.chain_time, r.iterations,
             1e3 * r.time_per_iteration, r.setup_time, r.suf_mean) for r in main]  # fmt: skip
    g = result["growth"]
    growth_body = [(d["task"], d["objective"], d["mode"], d["knots"], d["chain time exponent"],
                    d["time exponent"], d["iteration exponent"], d["per-iteration exponent"],
                    f"{d['chain time ratio']:.1f}×", f"{d['iteration ratio']:.2f}×") for d in g]  # fmt: skip
    first = rows[0].task
    reference = (21, "torque", first, "chain", "inverse")
    dyn = [r for r in rows if (r.knots, r.objective, r.task, r.mode, r.dynamics) == reference]
    text = [
        f"# Trajectory optimisation benchmark ({result['robot']}: {', '.join(result['tasks'])})\n",
        "IPOPT (MUMPS with AMD ordering, exact Hessian), inverse dynamics. 'chain': the objective's "
        "warm-start chain at that mesh (feasible → torque → objective; 'chain time' adds their IPOPT "
        "times). 'refine': "
        f"coarse-to-fine over {result['knots']} (the chain on the coarsest mesh, then the objective "
        "alone on each finer mesh from the previous level's solution and multipliers, interpolated; "
        "'refine, restore': from a feasibility solve started at the interpolated solution, primal only; "
        "'refine from K': as 'refine', from the second mesh; "
        "'chain time' is everything up to that level). The exact SUF is computed after the solve at "
        "every knot.\n",
        markdown_table(header, body),
        "\n## Growth with the horizon\n",
        "Least-squares slopes of log(value) against log(intervals); ratios are last over first knot count.\n",
        markdown_table(GROWTH_HEADER, growth_body),
        "\n## Inverse against forward dynamics (21 knots)\n",
        markdown_table(
            ("dynamics", "objective", "status", "IPOPT time [s]", "iterations", "set-up [s]"),
            [
                (r.dynamics, r.objective, r.status, r.wall_time, r.iterations, r.setup_time)
                for r in dyn + [r for r in rows if r.dynamics == "forward"]
            ],
        ),  # fmt: skip
        "\n## Jacobian evaluation per knot\n",
        markdown_table(
            ("function", "time per Jacobian [µs]"), [(k, 1e6 * v) for k, v in result["jacobians"].items()]
        ),  # fmt: skip
    ]
    return "\n".join(text) + "\n"


def write_bench_trajopt(result: dict, out: Path) -> None:
    """Write ``out`` (Markdown), a JSON copy and the growth plot (PNG) beside it."""
    payload = {**result, "rows": [asdict(r) for r in result["rows"]]}
    write_report(out, None, tables(result), payload, figures={".png": lambda path: growth_png(result, path)},
                 stamp=True)  # fmt: skip


def run(args: Namespace) -> str:
    """``suf bench trajopt``: every task, objective and mesh, written to ``--out``; returns the report."""
    from bench.arguments import robot_checkpoint, say
    from trajopt.model.robots import load_robot

    robot = load_robot(args.robot)
    surrogate = None
    if "suf-surrogate" in args.objectives:
        from trajopt.transcription.surrogate_binding import load_surrogate

        surrogate = load_surrogate(robot, robot_checkpoint(robot, args.checkpoint))
    result = bench_trajopt(robot, tuple(args.knots), tuple(args.tasks), tuple(args.objectives), surrogate,
                           refine=not args.no_refine, progress=say)  # fmt: skip
    write_bench_trajopt(result, Path(args.out))
    return tables(result)
