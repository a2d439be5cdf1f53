"""``suf-surrogate``: maximise the trained surrogate at every knot (``docs/DESIGN.md`` §4, §6, §7).

Reduced form (default): the planning cost (ensemble mean − κ·spread − trust-region penalty)
as callbacks with explicit derivatives (:mod:`trajopt.transcription.reduced_cost`). Lifted
form: one network, each hidden layer a block of variables tied by equalities
(:func:`~surrogate.network.casadi_export.lifted_mlp`). Binding a checkpoint to a loaded robot
and evaluating it numerically is :mod:`trajopt.transcription.surrogate_binding`.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from surrogate.cost import SurrogateCost
from surrogate.network.casadi_export import hidden_widths, lifted_mlp
from trajopt.transcription.objectives.base import (
    TORQUE_REGULARISER,
    Objective,
    motion_cost,
    motion_weight_of,
    torque_cost,
)
from trajopt.transcription.reduced_cost import ReducedCost, reduced_nlp, reduced_term

DEFAULT_MOTION_WEIGHT = 0.0
"""The motion term is off for the learned cost (why: ``docs/DESIGN.md`` §4.2)."""


class SufSurrogate(Objective):
    """Maximise ``Σ_k ρ̂(q_k, τ_k, λ_k)/(M−1)`` plus the torque regulariser."""

    name = "suf-surrogate"
    chain = ("feasible", "torque")
    needs_checkpoint = True
    summary = "maximise the trained surrogate's SUF (needs --checkpoint)"
    option_names = ("motion_weight",)

    def cost(self, c):
        """The network's sum over knots 0 … M−2, reduced (default) or lifted."""
        if c.objective.form == "reduced":
            return self._reduced_cost(c)
        return self._lifted_cost(c)

    def _reduced_cost(self, c):
        """``−Σ ρ̂_k/K`` as callbacks with explicit derivatives; ``info['reduced']`` builds the NLP."""
        frames = c.robot.spec.contact_frames
        K = c.task.knots - 1
        masks = np.array([[float(f in c.stance_of(k)) for f in frames] for k in range(K)]).reshape(
            K, len(frames)
        )
        normals = np.tile(c.task.normal(), len(frames))
        cost = ReducedCost(c.objective.surrogate, masks, normals, c.mu, c.functions)
        V = ca.vertcat(ca.vec(c.Q[:, :K]), ca.vec(c.T), ca.vec(c.L))
        f_rest = TORQUE_REGULARISER * torque_cost(c) + motion_weight_of(
            c.options, DEFAULT_MOTION_WEIGHT
        ) * motion_cost(c)
        f = f_rest - cost.callbacks["sum"](V) / K
        return f, {"reduced": (cost, V, f_rest, -1.0 / K)}

    def solver_setup(self, problem):
        """The reduced form's NLP with its own gradient and Hessian (None for the lifted form)."""
        if "reduced" not in problem.info:
            return None
        return reduced_nlp(problem, *problem.info["reduced"])

    def knot_cost(self, problem):
        """The reduced form: the rest of the cost, and the network's term with its own derivatives."""
        if "reduced" not in problem.info:
            return problem.f, None
        cost, V, f_rest, scale = problem.info["reduced"]
        return f_rest, reduced_term(problem, cost, V, scale)

    def _lifted_cost(self, c):
        """The lifted network's sum over knots 0 … M−2; ``info['lift']``: the consistent layer values."""
        surrogate: SurrogateCost = c.objective.surrogate
        if surrogate.kappa > 0 or surrogate.trust_weight > 0:
            from surrogate.errors import InvalidConfig

            raise InvalidConfig(
                "the lifted form plans with one network's value only: use the reduced form for "
                f"kappa {surrogate.kappa} and trust weight {surrogate.trust_weight}, or set both to 0"
            )
        features = surrogate.feature_function()
        frames = c.robot.spec.contact_frames
        normals = np.tile(c.task.normal(), len(frames))
        K = c.task.knots - 1
        columns = [features(c.Q[:, k], c.T[:, k], c.L[:, k], [float(f in c.stance_of(k)) for f in frames],
                            normals, c.mu) for k in range(K)]  # fmt: skip
        Z = []
        for layer, width in enumerate(hidden_widths(surrogate.arrays)):
            Z.append(c.b.variable(f"surrogate_z{layer}", width, K))
        rho, residuals, nested = lifted_mlp(surrogate.arrays, ca.horzcat(*columns), Z)
        for layer, r in enumerate(residuals):
            c.b.constrain(f"surrogate layer {layer}", r, 0.0, 0.0, knots=range(K))
        f = (
            -ca.sum2(rho) / K
            + TORQUE_REGULARISER * torque_cost(c)
            + motion_weight_of(c.options, DEFAULT_MOTION_WEIGHT) * motion_cost(c)
        )
        return f, {"lift": nested}

    def complete(self, problem, x0):
        """Set the lifted layer variables to their values at ``x0`` (nothing to do in reduced form)."""
        if "lift" not in problem.info:
            return x0
        lift = ca.Function("surrogate_lift", [problem.x], problem.info["lift"])
        x0 = x0.copy()
        values = lift(x0) if lift.n_out() > 1 else [lift(x0)]
        for layer, value in enumerate(values):
            problem.pack(x0, f"surrogate_z{layer}", np.array(value))
        return x0


OBJECTIVE = SufSurrogate()
