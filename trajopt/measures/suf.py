"""The SUF measures (DESIGN §3): the affine SUF, ρ*, the vertex rule and the best-force SUF ρ_best."""

from __future__ import annotations

from surrogate.card import TARGETS
from surrogate.features import TARGET_FEATURE_VERSIONS
from trajopt.defaults import DEFAULTS
from trajopt.measures.measure import Measure, register
from trajopt.model.conic import CONVERGED
from trajopt.suf.affine import SufBatchSolver
from trajopt.suf.best_forces import BestForceSolver, best_force_suf
from trajopt.suf.rho_star import true_suf_many, true_suf_of_state
from trajopt.suf.vertex import vertex_suf

NAN = float("nan")


def _affine_one(robot, state, frame=None):
    return SufBatchSolver(robot, frame).solve(state)


def _affine_many(robot, states, frame=None):
    return SufBatchSolver(robot, frame).solve_many(states)


def _rho(result) -> float:
    return result.rho if result.ok else NAN


AFFINE = register(Measure(
    "affine", TARGETS["affine"], "N", _affine_one, _affine_many, _rho,
    report_name="exact SUF mean",
    columns=("rho", "status", "iterations", "primal_residual", "dual_residual", "solve_time", "suf_attempts",
             "affine_binding"),
    value_column="rho", status_column="status", kept=CONVERGED, judge_field="affine_results",
    feature_version=TARGET_FEATURE_VERSIONS["affine"], datagen_label="affine", options=("frame",),
    gradient_labels=True, concave_in_forces=True,
))  # fmt: skip


def _true_one(robot, state, tol=DEFAULTS.rho_star_tol):
    return true_suf_of_state(robot, state, tol)


def _true_many(robot, states, tol=DEFAULTS.rho_star_tol):
    return true_suf_many(robot, states, tol)


TRUE = register(Measure(
    "true", TARGETS["true"], "N", _true_one, _true_many,
    lambda r: r.lower if r.ok else NAN, report_name="certified ρ* lower bound mean",
    columns=("rho_true_lower", "rho_true_upper", "true_status", "true_lps", "true_time", "true_binding"),
    value_column="rho_true_lower", status_column="true_status", kept=("converged",),
    judge_field="rho_star_results", feature_version=TARGET_FEATURE_VERSIONS["true"], datagen_label="both",
    options=("tol",), of_rho_star=True,
))  # fmt: skip


def _vertex_one(robot, state, directions=12):
    return vertex_suf(robot, state, directions)


def _vertex_many(robot, states, directions=12):
    return [vertex_suf(robot, s, directions) for s in states]


VERTEX = register(Measure(
    "vertex", "the vertex-rule bound ρ_vertex, a certified lower bound of ρ* (DESIGN §3.2)", "N",
    _vertex_one, _vertex_many, _rho, report_name="ρ_vertex mean", options=("directions",), of_rho_star=True,
))  # fmt: skip


def _best_one(robot, state):
    return best_force_suf(robot, state.q, state.contacts, state.mu, state.normals)


def best_of_states(robot, states) -> list:
    """ρ_best of each state's configuration with its contacts, μ and normals (one solver per contact set)."""
    solvers: dict[tuple[str, ...], BestForceSolver] = {}
    out = []
    for s in states:
        if s.contacts not in solvers:
            solvers[s.contacts] = BestForceSolver(robot, s.contacts)
        out.append(solvers[s.contacts].solve(s.q, s.mu, s.normals))
    return out


BEST = register(Measure(
    "best", TARGETS["best"], "N", _best_one, best_of_states,
    _rho, report_name="exact ρ_best mean", columns=("rho_best", "best_status", "best_time"),
    value_column="rho_best", status_column="best_status", kept=("solved",), judge_field="best_results",
    feature_version=TARGET_FEATURE_VERSIONS["best"], datagen_label="best", of_configuration=True,
))  # fmt: skip
