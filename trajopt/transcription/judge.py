"""Judge a trajectory the one way every number about it is reported (``docs/DESIGN.md`` §4).

Pinocchio validation, then at every knot 0 … M−2 the exact affine SUF (§3.1) and the
certified bounds of ρ* (§3.2), computed after the optimisation; and, given a surrogate,
its prediction and its error against the exact value of the label it learned. The
network's prediction is reported as such, never as the SUF.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from surrogate.cost import SurrogateCost
from surrogate.errors import InvalidConfig
from trajopt.defaults import DEFAULTS
from trajopt.metrics.cone_volume import ConeVolumeResult, ForceCone, cone_volume
from trajopt.model.robots import Robot
from trajopt.model.state import StanceState
from trajopt.suf.affine import AffineSufResult, SufBatchSolver
from trajopt.suf.best_forces import BestForceResult, BestForceSolver
from trajopt.suf.rho_star import TrueSufResult, true_suf_of_state
from trajopt.transcription.surrogate_binding import predict_trajectory
from trajopt.transcription.trajectory import Trajectory
from trajopt.transcription.validation import Validation, validate


def summary_stats(values: np.ndarray) -> dict[str, float]:
    """Min, mean and max of the finite values (NaN when there is none)."""
    ok = np.asarray(values, float)[np.isfinite(values)]
    if not ok.size:
        return {"min": float("nan"), "mean": float("nan"), "max": float("nan")}
    return {"min": float(ok.min()), "mean": float(ok.mean()), "max": float(ok.max())}


@dataclass(frozen=True)
class Judgement:
    """Everything measured about one trajectory after the solve."""

    validation: Validation
    states: tuple[StanceState, ...]
    """The stance states of knots 0 … M−2."""
    affine_results: tuple[AffineSufResult, ...]
    rho_star_results: tuple[TrueSufResult, ...] = ()
    """Empty when ρ* was not asked for."""
    prediction: np.ndarray | None = None
    """The surrogate's ρ̂ at every knot (None without a surrogate)."""
    target: str = ""
    """The label the surrogate learned: ``affine``, ``true``, ``cone`` or ``best``."""
    cone_results: tuple[ConeVolumeResult, ...] = ()
    """``cone`` surrogates: the exact cone volume of every knot, for the checkpoint's cone."""
    best_results: tuple[BestForceResult, ...] = ()
    """``best`` surrogates: ρ_best of every knot's configuration, contacts, μ and normals (DESIGN §3.5)."""

    @property
    def affine(self) -> np.ndarray:
        """Exact affine SUF [N] per knot (NaN where the solver did not converge)."""
        return np.array([r.rho if r.ok else np.nan for r in self.affine_results])

    @property
    def affine_stats(self) -> dict[str, float]:
        """Min, mean and max of the affine SUF profile."""
        return summary_stats(self.affine)

    @property
    def rho_star(self) -> np.ndarray:
        """(M−1, 2) certified lower, upper bounds of ρ* [N]; NaN where not converged or not computed."""
        if not self.rho_star_results:
            return np.full((len(self.states), 2), np.nan)
        rows = [(r.lower, r.upper) if r.ok else (np.nan, np.nan) for r in self.rho_star_results]
        return np.array(rows, float).reshape(-1, 2)

    @property
    def rho_star_stats(self) -> dict[str, float]:
        """Min, mean and max of the certified lower bound of ρ*."""
        return summary_stats(self.rho_star[:, 0])

    @property
    def prediction_error(self) -> np.ndarray | None:
        """``ρ̂ − label`` per knot, the label being the exact value of the surrogate's target."""
        if self.prediction is None:
            return None
        return self.prediction - self.label

    @property
    def label(self) -> np.ndarray:
        """The exact value of the surrogate's target per knot (affine, ρ* lower, ∛cone volume, ρ_best)."""
        if self.target == "true":
            return self.rho_star[:, 0]
        if self.target == "cone":
            return np.array([np.cbrt(r.volume) if r.ok else np.nan for r in self.cone_results])
        if self.target == "best":
            return np.array([r.rho if r.ok else np.nan for r in self.best_results], float)
        if self.target in ("affine", ""):
            return self.affine
        raise InvalidConfig(f"no exact label for a surrogate target {self.target!r}")

    def as_dict(self) -> dict:
        """JSON-ready summary."""
        out = {"validation": self.validation.as_dict(), "suf": self.affine_stats,
               "suf_failed_knots": int(np.sum(~np.isfinite(self.affine))),
               "true_suf": self.rho_star_stats}  # fmt: skip
        if self.prediction is not None:
            err = self.prediction_error
            out["surrogate"] = {"target": self.target, "prediction_mean": float(np.nanmean(self.prediction)),
                                "label_mean": summary_stats(self.label)["mean"],
                                "error_mean": float(np.nanmean(err)),
                                "error_abs_max": float(np.nanmax(np.abs(err)))}  # fmt: skip
        return out


def judge(
    robot: Robot,
    traj: Trajectory,
    ee_targets: dict[int, np.ndarray] | None = None,
    surrogate: SurrogateCost | None = None,
    rho_star: bool = True,
    tol: float = DEFAULTS.rho_star_tol,
) -> Judgement:
    """Validate ``traj`` with Pinocchio and evaluate the exact SUFs (and the surrogate) at every knot."""
    validation = validate(robot, traj, ee_targets)
    states = tuple(traj.states(robot))
    affine = tuple(SufBatchSolver(robot).solve_many(states))
    stars = tuple(true_suf_of_state(robot, s, tol) for s in states) if rho_star else ()
    prediction = predict_trajectory(surrogate, traj) if surrogate is not None else None
    cones = ()
    if surrogate is not None and surrogate.target == "cone":
        stored = surrogate.meta.training["cone"]
        cone = ForceCone(tuple(stored["axis"]), stored["half_angle_deg"], stored["faces"])
        cones = tuple(cone_volume(robot, s, cone) for s in states)
    best = best_of_states(robot, states) if surrogate is not None and surrogate.target == "best" else ()
    return Judgement(
        validation, states, affine, stars, prediction, surrogate.target if surrogate else "", cones, best
    )


def best_of_states(robot: Robot, states: tuple[StanceState, ...]) -> tuple[BestForceResult, ...]:
    """ρ_best of each state's configuration with its contacts, μ and normals (one solver per contact set)."""
    solvers: dict[tuple[str, ...], BestForceSolver] = {}
    out = []
    for s in states:
        if s.contacts not in solvers:
            solvers[s.contacts] = BestForceSolver(robot, s.contacts)
        out.append(solvers[s.contacts].solve(s.q, s.mu, s.normals))
    return tuple(out)


def judge_result(result, surrogate: SurrogateCost | None = None, rho_star: bool = True,
                 tol: float = DEFAULTS.rho_star_tol) -> Judgement:  # fmt: skip
    """:func:`judge` of a :class:`~trajopt.transcription.solve.TrajOptResult` with its task's EE targets."""
    problem = result.problem
    return judge(problem.robot, result.trajectory, problem.ee_targets, surrogate, rho_star, tol)
