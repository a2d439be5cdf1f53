"""The warm-start chain, the one way a plan is run (``docs/DESIGN.md`` §4).

``plan(robot, task, objective)`` solves the objective's chain (for example feasible → torque
→ suf-exact), each solve warm-started from the one before, from a quasi-static initial
guess. ``mesh`` of several knot counts refines it coarse to fine: the chain on the first
mesh, then the objective alone on each finer one, started from the previous level
interpolated (:mod:`trajopt.transcription.refine`). ``start_from`` warm-starts the objective
from an earlier plan instead of running its chain (benchmarks share one torque plan between
objectives). Each solve is :func:`trajopt.transcription.solve.solve`.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field

from surrogate.errors import InvalidTask, PlanFailed
from trajopt.model.robots import Robot
from trajopt.transcription.initial_guess import warm_start
from trajopt.transcription.knots.store import KnotFunctions
from trajopt.transcription.objectives.configured import ConfiguredObjective
from trajopt.transcription.problem import build_problem
from trajopt.transcription.refine import interpolate_duals, refined_start
from trajopt.transcription.solve import SolveOptions, TrajOptResult, solve
from trajopt.transcription.tasks import Task

REFINE_STARTS = ("duals", "restore", "primal")
"""How each finer mesh of a plan starts (DESIGN §4.2):

- ``duals`` (default): the previous level's solution and multipliers interpolated
  (:func:`~trajopt.transcription.refine.interpolate_duals`), IPOPT warm-started from both;
- ``restore``: a ``feasible`` solve from the interpolated solution first, then the objective
  from it, primal only;
- ``primal``: the interpolated solution, primal only.
"""


@dataclass
class ChainResult:
    """Every solve of a plan, in order, and which of them solved the objective on each mesh."""

    objective: ConfiguredObjective
    steps: list[TrajOptResult] = field(default_factory=list)
    """Every solve in order: the chain (or ``start_from``'s steps), then per finer mesh its
    restoration (start ``restore``) and its solve."""
    levels: list[TrajOptResult] = field(default_factory=list)
    """The objective's solve on each mesh, coarsest first (``steps`` holds them too)."""
    wall_time: float = 0.0
    """Seconds of the whole ``plan`` call (set-up included)."""

    @property
    def final(self) -> TrajOptResult:
        """The last solve: the objective on the finest mesh."""
        return self.steps[-1]

    @property
    def ipopt_time(self) -> float:
        """IPOPT seconds of every solve in ``steps``."""
        return sum(r.wall_time for r in self.steps)


def mesh_levels(mesh: int | Sequence[int] | None) -> tuple[int | None, ...]:
    """``mesh`` as knot counts per level: ``(None,)`` (the task's knots), one count, or increasing ones."""
    if mesh is None or isinstance(mesh, int):
        return (mesh,)
    levels = tuple(int(k) for k in mesh)
    if len(levels) < 1 or any(b <= a for a, b in zip(levels, levels[1:])) or levels[0] < 3:
        raise InvalidTask(f"refinement levels must increase from at least 3 knots, got {levels}")
    return levels


def plan(
    robot: Robot,
    task: Task,
    objective: ConfiguredObjective | str,
    *,
    mesh: int | Sequence[int] | None = None,
    start_from: ChainResult | None = None,
    refine_start: str = "duals",
    dynamics: str = "inverse",
    options: SolveOptions | None = None,
    functions: KnotFunctions | None = None,
) -> ChainResult:
    """Plan ``task`` with ``objective``; :class:`~surrogate.errors.PlanFailed` at the first failed solve.

    ``mesh``: the knots (default: the task's), or increasing knot counts, one level each:
    the chain on the first, the objective alone on each finer one, started as
    ``refine_start`` says (one of :data:`REFINE_STARTS`). ``start_from``: an earlier plan of
    the same task on the first mesh whose final solve warm-starts the objective in place of
    its chain; its steps open this plan's. ``options`` hold for every solve this call runs.
    ``functions``: the knot functions every solve shares (default: a new store for ``robot``).
    """
    configured = ConfiguredObjective.plain(objective)
    levels = mesh_levels(mesh)
    if refine_start not in REFINE_STARTS:
        raise InvalidTask(f"a refined level starts from one of {REFINE_STARTS}, got {refine_start!r}")
    begun = time.perf_counter()
    functions = functions if functions is not None else KnotFunctions.for_robot(robot)
    result = ChainResult(configured)
    if start_from is None:
        for name in configured.objective.chain:
            previous = result.steps[-1] if result.steps else None
            result.steps.append(_stage(robot, task, ConfiguredObjective(name), previous, levels[0], dynamics,
                                       options, functions))  # fmt: skip
    else:
        result.steps.extend(start_from.steps)
    previous = result.steps[-1] if result.steps else None
    result.levels.append(_stage(robot, task, configured, previous, levels[0], dynamics, options, functions))
    result.steps.append(result.levels[-1])
    for knots in levels[1:]:
        result.steps += _refined(robot, task, configured, result.steps[-1], knots, dynamics, options,
                                 refine_start, functions)  # fmt: skip
        result.levels.append(result.steps[-1])
    result.wall_time = time.perf_counter() - begun
    return result


def _checked(result: TrajOptResult) -> TrajOptResult:
    if not result.success:
        raise PlanFailed(result)
    return result


def _stage(robot: Robot, task: Task, objective: ConfiguredObjective, previous: TrajOptResult | None,
           knots: int | None, dynamics: str, options: SolveOptions | None,
           functions: KnotFunctions) -> TrajOptResult:  # fmt: skip
    """One solve of the chain, warm-started from ``previous`` (on the same mesh) when there is one."""
    problem = build_problem(robot, task, objective, knots, dynamics, functions)
    if previous is not None and previous.problem is not None and previous.problem.knots != problem.knots:
        raise InvalidTask(f"a plan on {problem.knots} knots cannot start from one on "
                          f"{previous.problem.knots}")  # fmt: skip
    return _checked(solve(problem, options, warm_start(problem, previous) if previous is not None else None))


def _refined(robot: Robot, task: Task, objective: ConfiguredObjective, previous: TrajOptResult, knots: int,
             dynamics: str, options: SolveOptions | None, start: str,
             functions: KnotFunctions) -> list[TrajOptResult]:  # fmt: skip
    """The objective on ``knots`` from the coarser ``previous``, after its restoration (``restore``)."""
    problem = build_problem(robot, task, objective, knots, dynamics, functions)
    if start == "restore":
        feasible = build_problem(robot, task, "feasible", knots, dynamics, functions)
        restored = _checked(solve(feasible, options, refined_start(feasible, previous)))
        return [restored, _checked(solve(problem, options, warm_start(problem, restored)))]
    x0 = refined_start(problem, previous)
    duals = interpolate_duals(previous, problem) if start == "duals" else None
    return [_checked(solve(problem, options, x0, duals))]
