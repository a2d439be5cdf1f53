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
from trajopt.defaults import DEFAULTS
from trajopt.measures import PRIMARY, get_measure, get_target
from trajopt.metrics.cone_volume import ConeVolumeResult
from trajopt.model.robots import Robot
from trajopt.model.state import StanceState
from trajopt.suf.affine import AffineSufResult
from trajopt.suf.best_forces import BestForceResult
from trajopt.suf.rho_star import TrueSufResult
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
    """The measure the surrogate learned (:func:`trajopt.measures.get_target`); empty without one."""
    cone_results: tuple[ConeVolumeResult, ...] = ()
    """``cone`` surrogates: the exact cone volume of every knot, for the checkpoint's cone."""
    best_results: tuple[BestForceResult, ...] = ()
    """``best`` surrogates: ρ_best of every knot's configuration, contacts, μ and normals (DESIGN §3.5).

    A surrogate's target names its field here (:attr:`~trajopt.measures.Measure.judge_field`)."""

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
        """The exact value of the surrogate's target per knot (:meth:`Measure.value` of its judge field)."""
        measure = get_target(self.target or PRIMARY)
        results = getattr(self, measure.judge_field)
        return measure.values(results) if results else np.full(len(self.states), np.nan)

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
    affine, star = get_measure(PRIMARY), get_measure("true")
    stars = tuple(star.compute_many(robot, states, tol=tol)) if rho_star else ()
    results = {affine.judge_field: tuple(affine.compute_many(robot, states)), star.judge_field: stars}
    if surrogate is None:
        return Judgement(validation, states, **results)
    target = get_target(surrogate.target)
    if target.judge_field not in results:  # the surrogate's own measure, where the judge has not computed it
        options = target.options_of_training(surrogate.meta.training)
        results[target.judge_field] = tuple(target.compute_many(robot, states, **options))
    prediction = predict_trajectory(surrogate, traj)
    return Judgement(validation, states, prediction=prediction, target=surrogate.target, **results)


def judge_result(result, surrogate: SurrogateCost | None = None, rho_star: bool = True,
                 tol: float = DEFAULTS.rho_star_tol) -> Judgement:  # fmt: skip
    """:func:`judge` of a :class:`~trajopt.transcription.solve.TrajOptResult` with its task's EE targets."""
    problem = result.problem
    return judge(problem.robot, result.trajectory, problem.ee_targets, surrogate, rho_star, tol)
