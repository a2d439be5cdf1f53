"""One block's rows at one knot as CasADi functions of that knot's variables, with their derivatives.

A :class:`KnotFunction` holds three functions of the knot's stacked variables ``z`` and its
constants ``c`` (the step, a target: numbers that differ between knots or plans but are not
variables, so that one compiled function serves every mesh):

- ``value(z, c) → g`` (the rows);
- ``jacobian(z, c) → (g, nz(∂g/∂z))``;
- ``hessian(z, c, w) → nz(triu ∇²_z wᵀg)``;

and the sparsity patterns of the two derivatives (local row/column of every nonzero, in
the order of the outputs). Outputs are dense vectors of nonzeros so that ``map`` over the
knots gives one column per knot and the NLP's sparse Jacobian and Hessian are an index
gather of them (:mod:`trajopt.transcription.knots.assembly`). The three functions are
SX functions here, or the same functions loaded from a compiled library
(:mod:`trajopt.transcription.knots.cache`).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np


@dataclass(frozen=True)
class Pattern:
    """Local positions of a derivative's nonzeros, in output order."""

    rows: np.ndarray
    cols: np.ndarray

    @classmethod
    def of(cls, sparsity: ca.Sparsity) -> Pattern:
        """The nonzeros of ``sparsity`` in CasADi's column-major order."""
        rows, cols = sparsity.get_triplet()
        return cls(np.asarray(rows, dtype=np.int64), np.asarray(cols, dtype=np.int64))

    @property
    def nnz(self) -> int:
        """Number of nonzeros."""
        return int(self.rows.size)


@dataclass(frozen=True)
class KnotFunction:
    """A block's rows at one knot and their first and second derivatives (see the module docstring)."""

    name: str
    key: str
    """Everything the functions depend on, hashed (the compiled library's file name)."""
    n_in: int
    n_out: int
    n_constants: int
    value: ca.Function
    jacobian: ca.Function
    hessian: ca.Function
    jacobian_pattern: Pattern
    hessian_pattern: Pattern
    compiled: bool = False


def derivative_functions(name: str, fun: ca.Function, constants: int = 0) -> tuple[list, Pattern, Pattern]:
    """The value, Jacobian and Hessian functions of ``fun`` (SX, one output) in its stacked inputs.

    The last ``constants`` inputs of ``fun`` are the constants ``c``, the others the variables
    ``z``. Returns the three functions (``name``, ``name_jac``, ``name_hess``) and the two patterns.
    """
    if fun.n_out() != 1:
        raise ValueError(f"knot function {fun.name()!r} must have one output, has {fun.n_out()}")
    inputs = [ca.SX.sym(fun.name_in(i), fun.sparsity_in(i)) for i in range(fun.n_in())]
    n_z = len(inputs) - constants
    z = ca.vertcat(*[ca.vec(i) for i in inputs[:n_z]])
    c = ca.vertcat(ca.SX(0, 1), *[ca.vec(i) for i in inputs[n_z:]])
    g = ca.vec(fun(*inputs))
    w = ca.SX.sym("w", g.shape[0])
    J = ca.jacobian(g, z)
    H = ca.triu(ca.hessian(ca.dot(w, g), z)[0])
    functions = [
        ca.Function(name, [z, c], [g], ["z", "c"], ["g"]),
        ca.Function(f"{name}_jac", [z, c], [g, ca.vec(J.nz[:])], ["z", "c"], ["g", "jac"]),
        ca.Function(f"{name}_hess", [z, c, w], [ca.vec(H.nz[:])], ["z", "c", "w"], ["hess"]),
    ]
    return functions, Pattern.of(J.sparsity()), Pattern.of(H.sparsity())


def knot_function(name: str, key: str, fun: ca.Function, constants: int = 0) -> KnotFunction:
    """A :class:`KnotFunction` evaluated by CasADi's SX virtual machine (``constants``: see above)."""
    (value, jac, hess), jp, hp = derivative_functions(name, fun, constants)
    return KnotFunction(name, key, value.size1_in(0), value.size1_out(0), value.size1_in(1), value, jac, hess,
                        jp, hp)  # fmt: skip


def stacked(fun: ca.Function) -> ca.Function:
    """``fun`` (SX) with its outputs stacked into one column, in order."""
    inputs = fun.sx_in()
    return ca.Function(
        fun.name(), inputs, [ca.vertcat(*[ca.vec(o) for o in fun(*inputs)])], fun.name_in(), ["out"]
    )
