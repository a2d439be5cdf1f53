"""``suf bench levers``: each lever against the iteration growth of the SUF objectives (DESIGN §4.2).

For every task and knot count the torque chain (feasible → torque) is solved once; then the
SUF objective is solved from it once per lever, so that the levers share their start. Per
solve: final-solve iterations and IPOPT time, the chain time (the shared torque chain plus this
solve), and the exact affine SUF mean computed after the solve at every knot. Per lever: the
iteration and chain-time ratios of each mesh over the coarsest.
"""

from __future__ import annotations

from argparse import Namespace
from dataclasses import asdict, dataclass
from pathlib import Path

from bench.report import write_report
from surrogate.errors import PlanFailed
from trajopt.model.robots import Robot
from trajopt.reports.tables import markdown_table
from trajopt.transcription.chain import plan
from trajopt.transcription.judge import judge_result
from trajopt.transcription.objectives.configured import ConfiguredObjective
from trajopt.transcription.solve import SolveOptions
from trajopt.transcription.tasks import get_task

SQUARED = (("cone_form", "squared"), ("motion_weight", 0.0))
"""The formulation before this benchmark's levers: squared cones, no motion term."""
NORM = (("cone_form", "norm"), ("motion_weight", 0.0))
SQUARED_MOTION = (("cone_form", "squared"), ("motion_weight", 1e-2))
NORM_MOTION = (("cone_form", "norm"), ("motion_weight", 1e-2))
"""The default formulation: smoothed-norm cones and the motion term."""


@dataclass(frozen=True)
class Lever:
    """One setting of the final solve, everything else as the package's defaults."""

    name: str
    objective: str = "suf-exact"
    objective_options: tuple[tuple[str, object], ...] = SQUARED
    ipopt: tuple[tuple[str, object], ...] = ()
    scale_variables: bool = False


LEVERS = (
    Lever("squared cones (the formulation before)"),
    Lever("squared, monotone μ from 1e-2", ipopt=(("mu_strategy", "monotone"), ("mu_init", 1e-2))),
    Lever("squared, nlp_scaling_max_gradient 10", ipopt=(("nlp_scaling_max_gradient", 10.0),)),
    Lever("squared, variable scaling", scale_variables=True),
    Lever("norm cones", objective_options=(("cone_form", "norm"), ("motion_weight", 0.0))),
    Lever(
        "squared, motion weight 1e-2", objective_options=(("cone_form", "squared"), ("motion_weight", 1e-2))
    ),
    Lever(
        "norm cones, motion weight 1e-2", objective_options=(("cone_form", "norm"), ("motion_weight", 1e-2))
    ),
    Lever(
        "norm cones, motion weight 1e-2, MUMPS automatic ordering and MC64 scaling",
        objective_options=NORM_MOTION,
        ipopt=(("mumps_pivot_order", 7), ("mumps_permuting_scaling", 7)),
    ),  # fmt: skip
    Lever(
        "norm cones, motion weight 1e-2, variable scaling",
        objective_options=(("cone_form", "norm"), ("motion_weight", 1e-2)),
        scale_variables=True,
    ),  # fmt: skip
)
"""The levers of ``suf bench levers`` (suf-exact); :data:`SURROGATE_LEVERS` are added with a checkpoint."""

SURROGATE_LEVERS = (
    Lever("suf-surrogate, no motion term", "suf-surrogate", (("motion_weight", 0.0),)),
    Lever("suf-surrogate, motion weight 1e-2", "suf-surrogate", (("motion_weight", 1e-2),)),
    Lever("suf-surrogate, variable scaling", "suf-surrogate", (("motion_weight", 0.0),), (), True),
    Lever(
        "suf-surrogate, MUMPS automatic ordering and MC64 scaling",
        "suf-surrogate",
        (("motion_weight", 0.0),),
        ipopt=(("mumps_pivot_order", 7), ("mumps_permuting_scaling", 7)),
    ),  # fmt: skip
)


@dataclass(frozen=True)
class LeverRow:
    """One final solve of the benchmark."""

    task: str
    lever: str
    objective: str
    knots: int
    status: str
    iterations: int
    wall_time: float
    chain_time: float
    suf_mean: float


MAX_ITER = 500
"""IPOPT iterations a lever's solve may take; one that needs more is reported as not converged."""


def bench_levers(robot: Robot, knots=(11, 41, 81), tasks=("pick-place", "hand-wheel"), levers=LEVERS,
                 surrogate=None, progress=None, max_iter: int = MAX_ITER) -> dict:  # fmt: skip
    """Run every lever at every mesh of every task; ``surrogate`` is needed by suf-surrogate levers."""
    say = progress or (lambda text: None)
    knots = tuple(sorted(knots))
    rows = []
    for task_name in tasks:
        task = get_task(task_name)
        for m in knots:
            say(f"{task_name} {m} knots: torque chain")
            chain = plan(robot, task, "torque", mesh=m)
            base = chain.ipopt_time
            for lever in levers:
                say(f"{task_name} {m} knots: {lever.name}")
                options = SolveOptions(max_iter, ipopt=lever.ipopt, scale_variables=lever.scale_variables)
                model = surrogate if lever.objective == "suf-surrogate" else None
                try:
                    own = ConfiguredObjective(lever.objective, dict(lever.objective_options), model)
                    r = plan(robot, task, own, mesh=m, start_from=chain, options=options).final
                    suf = judge_result(r, rho_star=False).affine_stats["mean"]
                except PlanFailed as exc:
                    r, suf = exc.result, float("nan")
                rows.append(LeverRow(task_name, lever.name, lever.objective, m, r.status, r.iterations,
                                     r.wall_time, base + r.wall_time, suf))  # fmt: skip
    return {"robot": robot.name, "tasks": list(tasks), "knots": list(knots), "rows": rows,
            "summary": summary(rows), "max_iter": max_iter}  # fmt: skip


def summary(rows: list[LeverRow]) -> list[dict]:
    """Per task and lever: iterations per mesh, and iteration and chain-time ratios over the coarsest."""
    out = []
    for task, lever in dict.fromkeys((r.task, r.lever) for r in rows):
        sel = sorted((r for r in rows if (r.task, r.lever) == (task, lever)), key=lambda r: r.knots)
        first = sel[0]
        item = {"task": task, "lever": lever, "iterations": " / ".join(str(r.iterations) for r in sel)}
        for r in sel[1:]:
            item[f"iterations {r.knots}/{first.knots}"] = f"{r.iterations / max(first.iterations, 1):.2f}×"
            item[f"chain time {r.knots}/{first.knots}"] = f"{r.chain_time / first.chain_time:.1f}×"
        item["total iterations"] = sum(r.iterations for r in sel)
        item["exact SUF mean [N]"] = " / ".join(f"{r.suf_mean:.2f}" for r in sel)
        item["all solved"] = all(r.status in ("Solve_Succeeded", "Solved_To_Acceptable_Level") for r in sel)
        out.append(item)
    return out


def tables(result: dict) -> str:
    """Markdown report of :func:`bench_levers`."""
    header = ("task", "lever", "objective", "knots", "status", "iterations", "IPOPT time [s]",
              "chain time [s]", "exact SUF mean [N]")  # fmt: skip
    body = [(r.task, r.lever, r.objective, r.knots, r.status, r.iterations, r.wall_time, r.chain_time,
             r.suf_mean) for r in result["rows"]]  # fmt: skip
    summary_rows = result["summary"]
    return "\n".join([
        f"# Levers against the iteration growth ({result['robot']}: {', '.join(result['tasks'])})\n",
        "Per task and mesh the torque chain (feasible → torque) is solved once; each lever's SUF solve "
        "starts from it. 'iterations' and 'IPOPT time' are the SUF solve's; 'chain time' adds the "
        f"torque chain. The exact SUF is computed after the solve at every knot. A solve may take "
        f"{result['max_iter']} IPOPT iterations.\n",
        "## Growth per lever\n",
        markdown_table(tuple(summary_rows[0]), [tuple(d.values()) for d in summary_rows]),
        "\n## Every solve\n",
        markdown_table(header, body),
    ]) + "\n"  # fmt: skip


def write_bench_levers(result: dict, out: Path) -> None:
    """Write ``out`` (Markdown) and a JSON copy beside it."""
    payload = {**result, "rows": [asdict(r) for r in result["rows"]]}
    write_report(out, None, tables(result), payload, stamp=True)


def run(args: Namespace) -> str:
    """``suf bench levers``: every lever (suf-surrogate's with a checkpoint) on every mesh; the report."""
    from bench.arguments import robot_checkpoint, say
    from trajopt.model.robots import load_robot

    robot = load_robot(args.robot)
    levers, surrogate = LEVERS, None
    if args.checkpoint != "none":
        from trajopt.transcription.surrogate_binding import load_surrogate

        surrogate = load_surrogate(robot, robot_checkpoint(robot, args.checkpoint, none_ok=True))
        levers = LEVERS + SURROGATE_LEVERS
    levers = tuple(lever for lever in levers if not any(text in lever.name for text in args.without))
    result = bench_levers(robot, tuple(args.knots), tuple(args.tasks), levers, surrogate, say, args.max_iter)
    write_bench_levers(result, Path(args.out))
    return tables(result)
