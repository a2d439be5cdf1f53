"""The mutable builder of the NLP and the context its constraint and objective adders share.

Used only while :func:`~trajopt.transcription.problem.build_problem` runs; the result is the
immutable-by-convention :class:`~trajopt.transcription.problem.TrajOptProblem`.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

from trajopt.model.robots import Robot
from trajopt.model.symbolic import SymbolicRobot
from trajopt.transcription.knots.function import KnotFunction
from trajopt.transcription.knots.store import KnotFunctions
from trajopt.transcription.tasks import Task

if TYPE_CHECKING:
    from trajopt.transcription.objectives.configured import ConfiguredObjective


@dataclass
class Block:
    """A named range of constraint rows.

    ``knots``: the knots the rows belong to, the same number of rows per knot, knot after knot
    (a mapped constraint's columns); empty for a block that belongs to no knot. Coarse-to-fine
    warm starts interpolate the multipliers along them, and scale them with the mesh as
    ``point`` and ``costate_rows`` say (DESIGN §4.2).
    """

    name: str
    start: int
    stop: int
    knots: tuple[int, ...] = ()
    point: bool = False
    """A condition at one instant (an EE target, a swing clearance): its multipliers do not
    scale with the mesh. Otherwise the block is a path constraint, imposed at every knot of a
    span, and its multipliers are a density times the step."""
    costate_rows: tuple[int, int] = (0, 0)
    """Rows ``[a, b)`` of each knot that are a difference equation (``q_{k+1} − q_k ⊖ h v``):
    their multipliers approximate the costate and do not scale with the mesh either."""

    @property
    def rows_per_knot(self) -> int:
        """Rows of one knot (all rows for a block of no knot)."""
        return (self.stop - self.start) // max(len(self.knots), 1)


@dataclass(frozen=True)
class MappedCall:
    """Rows from ``start`` on: ``function`` at each column of ``vertcat(args)`` (entries of the variables)."""

    name: str
    start: int
    function: KnotFunction
    args: tuple[ca.MX, ...]
    constants: np.ndarray
    """(n_constants, knots) constant inputs."""


class Builder:
    """Accumulates variables, constraints and their bounds, in order.

    Rows are either mapped knot functions (:meth:`constrain_mapped`, kept in ``mapped``) or
    plain expressions (:meth:`constrain`, kept in ``remainder`` as ``(first row, expression)``).
    """

    def __init__(self):
        self.vars, self.layout, self.offset = [], {}, 0
        self.g, self.lbg, self.ubg, self.blocks, self.rows = [], [], [], [], 0
        self.mapped: list[MappedCall] = []
        self.remainder: list[tuple[int, ca.MX]] = []

    def variable(self, name: str, rows: int, cols: int) -> ca.MX:
        """A new ``rows × cols`` variable block (stored column-major)."""
        sym = ca.MX.sym(name, rows, cols)
        self.vars.append(ca.vec(sym))
        self.layout[name] = (self.offset, (rows, cols))
        self.offset += rows * cols
        return sym

    def constrain(self, name: str, expr: ca.MX, lb: float | np.ndarray, ub: float | np.ndarray,
                  knots: Sequence[int] = (), point: bool = False,
                  costate_rows: tuple[int, int] = (0, 0)) -> None:  # fmt: skip
        """``lb ≤ expr ≤ ub`` as a named block (skipped when empty); the rest: see :class:`Block`.

        With ``knots``, ``expr`` has one column per knot (or is already their stacked columns).
        """
        start = self._add(name, expr, lb, ub, knots, point, costate_rows)
        if start is not None:
            self.remainder.append((start, ca.vec(expr)))

    def constrain_mapped(self, name: str, function: KnotFunction, args: Sequence[ca.MX], lb, ub,
                         knots: Sequence[int], point: bool = False, costate_rows: tuple[int, int] = (0, 0),
                         constants: np.ndarray | None = None) -> None:  # fmt: skip
        """``lb ≤ function(z_k, c_k) ≤ ub`` at each of ``knots``, ``z_k`` column ``k`` of ``vertcat(args)``.

        Each argument has one column per knot and must be entries of the variables (their
        positions index the knot's inputs, :mod:`trajopt.transcription.knots.assembly`).
        ``constants``: ``c_k`` as columns, or one column for every knot.
        """
        args, n = tuple(args), len(knots)
        given = np.zeros((0, 1)) if constants is None else np.asarray(constants, float)
        c = given.reshape(function.n_constants, -1) if given.size else np.zeros((function.n_constants, 1))
        c = np.broadcast_to(c, (function.n_constants, n)).copy()
        expr = function.value.map(n)(ca.vertcat(*args), c)
        start = self._add(name, expr, lb, ub, knots, point, costate_rows)
        if start is not None:
            self.mapped.append(MappedCall(name, start, function, args, c))

    def _add(self, name, expr, lb, ub, knots, point, costate_rows) -> int | None:
        """Append the rows; their first row, or None for an empty block."""
        expr = ca.vec(expr)
        n = expr.shape[0]
        if n == 0:
            return None
        if knots and n % len(knots):
            raise ValueError(f"constraint block {name!r}: {n} rows do not split over {len(knots)} knots")
        self.g.append(expr)
        self.lbg.append(np.broadcast_to(lb, (n,)).astype(float))
        self.ubg.append(np.broadcast_to(ub, (n,)).astype(float))
        self.blocks.append(
            Block(name, self.rows, self.rows + n, tuple(int(k) for k in knots), point, costate_rows)
        )
        self.rows += n
        return self.rows - n


def stance_groups(
    knots: range, stance_of: Callable[[int], tuple[str, ...]]
) -> dict[tuple[str, ...], list[int]]:
    """Knots grouped by their stance, in order of first appearance."""
    groups: dict[tuple[str, ...], list[int]] = {}
    for k in knots:
        groups.setdefault(stance_of(k), []).append(k)
    return groups


@dataclass
class Context:
    """What the constraint and objective adders of ``build_problem`` share."""

    robot: Robot
    task: Task
    sym: SymbolicRobot
    b: Builder
    Q: ca.MX
    V: ca.MX
    T: ca.MX
    L: ca.MX
    mu: float
    dynamics: str
    objective: ConfiguredObjective
    """The objective being transcribed, with its own settings (and, for a learned cost, its surrogate)."""
    functions: KnotFunctions
    """The plan's knot functions (built once, shared by its solves)."""
    extra: dict = field(default_factory=dict)
    """Variables an objective adds (for example ``rho`` and ``K``), by name."""

    @property
    def options(self) -> dict:
        """The objective's own settings (its ``option_names``)."""
        return self.objective.options

    def stance_of(self, k: int) -> tuple[str, ...]:
        """Feet in contact at knot ``k``."""
        return self.task.stance(self.robot, k)
