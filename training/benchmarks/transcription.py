"""``suf bench trajopt``: timings of the transcription on pick-place (DESIGN §4–5).

For 11, 21 and 41 knots it runs the warm-start chain feasible → torque → suf-exact and
reports, per solve, IPOPT wall time, iterations, time per iteration, set-up time and the
exact post-hoc SUF mean. It also times the Jacobians of the per-knot dynamics and SUF
functions, and compares inverse with forward dynamics at 21 knots.
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import casadi as ca
import numpy as np

from trajopt.model.robots import Robot
from trajopt.model.symbolic import SymbolicRobot
from trajopt.reports.tables import markdown_table
from trajopt.transcription.constraints.dynamics import dynamics_defect
from trajopt.transcription.constraints.suf import suf_constraints
from trajopt.transcription.judge import judge_result
from trajopt.transcription.solve import SolveOptions, plan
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
        "SUF constraints": suf_constraints(sym, contacts, normals, robot.spec.friction, robot.spec.ee_frame),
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


def bench_trajopt(robot: Robot, knots=(11, 21, 41), task_name: str = "pick-place") -> dict:
    """Run the benchmark; returns rows and Jacobian timings."""
    task = get_task(task_name)
    jacobians = jacobian_timings(robot, task.step)
    rows: list[SolveRow] = []
    options = SolveOptions()

    def record(chain, dynamics):
        for r in chain:
            check = judge_result(r, rho_star=False)
            rows.append(
                SolveRow(
                    r.problem.knots,
                    r.objective,
                    dynamics,
                    r.status,
                    r.wall_time,
                    r.iterations,
                    r.time_per_iteration,
                    r.setup_time,
                    check.affine_stats["mean"],
                )  # fmt: skip
            )

    for m in knots:
        record(plan(robot, task, "suf-exact", m, "inverse", options), "inverse")
    record(plan(robot, task, "torque", 21, "forward", options), "forward")
    return {
        "task": task_name,
        "robot": robot.name,
        "rows": rows,
        "jacobians": jacobians,
    }


def tables(result: dict) -> str:
    """Markdown report of :func:`bench_trajopt`."""
    rows = result["rows"]
    main = [r for r in rows if r.dynamics == "inverse"]
    header = ("knots", "objective", "status", "IPOPT time [s]", "iterations", "time/iteration [ms]",
              "set-up [s]", "exact SUF mean [N]")  # fmt: skip
    body = [
        (
            r.knots,
            r.objective,
            r.status,
            r.wall_time,
            r.iterations,
            1e3 * r.time_per_iteration,
            r.setup_time,
            r.suf_mean,
        )
        for r in main
    ]
    ratios = []
    for m in sorted({r.knots for r in main}):
        by = {r.objective: r for r in main if r.knots == m}
        ratios.append((m, by["suf-exact"].wall_time / by["feasible"].wall_time,
                       by["suf-exact"].suf_mean / by["torque"].suf_mean - 1))  # fmt: skip
    dyn = [r for r in rows if r.knots == 21 and r.objective in ("feasible", "torque")]
    text = [
        f"# Trajectory optimisation benchmark ({result['robot']}, {result['task']})\n",
        "Warm-start chain feasible → torque → suf-exact, inverse dynamics, IPOPT (MUMPS, exact Hessian).\n",
        markdown_table(header, body),
        "\n## suf-exact against feasible\n",
        markdown_table(
            ("knots", "time ratio suf-exact / feasible", "SUF mean gain over torque"),
            [(m, f"{t:.1f}×", f"{100 * g:+.1f} %") for m, t, g in ratios],
        ),  # fmt: skip
        "\n## Inverse against forward dynamics (21 knots)\n",
        markdown_table(
            ("dynamics", "objective", "status", "IPOPT time [s]", "iterations", "set-up [s]"),
            [(r.dynamics, r.objective, r.status, r.wall_time, r.iterations, r.setup_time) for r in dyn],
        ),
        "\n## Jacobian evaluation per knot\n",
        markdown_table(
            ("function", "time per Jacobian [µs]"), [(k, 1e6 * v) for k, v in result["jacobians"].items()]
        ),  # fmt: skip
    ]
    return "\n".join(text) + "\n"


def write_bench_trajopt(result: dict, out: Path) -> None:
    """Write ``out`` (Markdown) and a JSON copy beside it."""
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(tables(result))
    payload = {**result, "rows": [asdict(r) for r in result["rows"]]}
    out.with_suffix(".json").write_text(json.dumps(payload, indent=2) + "\n")
