"""What a row's labels are: the affine SUF (§3.1), the true SUF ρ* (§3.2), both, the cone volume, or ρ_best.

The cone volume is the thesis' g_F metric (DESIGN §4.1), and ρ_best the best-force SUF of
the row's configuration (DESIGN §3.5); each is labelled with the affine SUF.

``--label`` picks which measures (:mod:`trajopt.measures`) are computed
(:data:`LABEL_MEASURES`); each measure names its columns. Columns of a measure that is not
computed are NaN with status ``not_labelled`` in a fresh dataset; a relabelled dataset keeps
its parent's.
"""

from __future__ import annotations

import time

import numpy as np

from trajopt.measures import get_measure
from trajopt.metrics.cone_volume import ConeVolumeResult, ForceCone, cone_volume
from trajopt.model.contacts import AllContacts
from trajopt.model.robots import Robot
from trajopt.model.state import StanceState, make_state
from trajopt.suf.affine import AffineSufResult
from trajopt.suf.best_forces import BestForceResult, best_force_suf
from trajopt.suf.rho_star import TrueSufResult, true_suf_of_state
from trajopt.suf.sensitivity import directional_derivatives, random_directions

LABEL_MEASURES = {"affine": ("affine",), "true": ("true",), "both": ("affine", "true"),
                  "cone": ("affine", "cone"), "best": ("affine", "best")}  # fmt: skip
"""``--label`` → the measures its rows carry. ``cone``: the affine SUF and the cone volume vol(P′ ∩ C) of
the dataset's force cone (fixed base); ``best``: the affine SUF and the best-force SUF ρ_best."""
LABELS = tuple(LABEL_MEASURES)
NOT_LABELLED = "not_labelled"


def labels_with(measure: str) -> tuple[str, ...]:
    """The labels whose rows carry the measure ``measure``."""
    return tuple(label for label, names in LABEL_MEASURES.items() if measure in names)


def computes(label: str, measure: str) -> bool:
    """True when rows of ``label`` carry the measure ``measure``."""
    return measure in LABEL_MEASURES[label]


def needs_cone(label: str) -> bool:
    """True when a measure of ``label`` is defined for a force cone (``--cone-axis``, ``--cone-angle``)."""
    return any(get_measure(m).needs_cone for m in LABEL_MEASURES[label])


AFFINE_LABELS = labels_with("affine")
"""Labels whose rows carry the affine SUF."""
TRUE_LABELS = labels_with("true")
"""Labels whose rows carry the ρ* bounds."""


def binding_kinds(names) -> str:
    """``friction``, ``torque``, ``friction+torque`` or ``none``: the kinds among binding row names."""
    kinds = sorted({n.split()[0] for n in names})
    return "+".join(kinds) or "none"


def affine_columns(result: AffineSufResult | None) -> dict:
    """The affine-SUF columns of a row (``None``: not labelled)."""
    if result is None:
        nan = float("nan")
        return {"rho": nan, "status": NOT_LABELLED, "iterations": 0, "primal_residual": nan,
                "dual_residual": nan, "solve_time": 0.0, "suf_attempts": 0, "affine_binding": ""}  # fmt: skip
    return {
        "rho": float(result.rho), "status": result.status, "iterations": int(result.iterations),
        "primal_residual": float(result.primal_residual), "dual_residual": float(result.dual_residual),
        "solve_time": float(result.solve_time), "suf_attempts": int(result.attempts),
        "affine_binding": binding_kinds(b.name for b in result.binding) if result.ok else "",
    }  # fmt: skip


def gradient_columns(derivatives: tuple[np.ndarray, np.ndarray] | None) -> dict:
    """The gradient labels of a row: directions ``u`` (P × |θ|, flattened) and ``dρ/du`` (P).

    ``None``: not labelled (both empty). See :mod:`trajopt.suf.sensitivity` for ``θ``.
    """
    if derivatives is None:
        return {"grad_dirs": [], "grad_rho": []}
    directions, values = derivatives
    return {"grad_dirs": np.asarray(directions, float).ravel().tolist(),
            "grad_rho": np.asarray(values, float).tolist()}  # fmt: skip


def affine_with_gradients(solver, state: StanceState, rng, count: int) -> tuple[AffineSufResult, dict]:
    """The affine SUF of ``state`` and, for ``count`` > 0, its derivatives along random directions."""
    if count == 0:
        return solver.solve(state), gradient_columns(None)
    directions = random_directions(solver.robot, state, rng, count)
    result, values = directional_derivatives(solver, state, directions, explain=True)
    return result, gradient_columns((directions, values) if result.ok else None)


def true_columns(result: TrueSufResult | None) -> dict:
    """The ρ* columns of a row (``None``: not labelled)."""
    if result is None:
        return {"rho_true_lower": float("nan"), "rho_true_upper": float("nan"), "true_status": NOT_LABELLED,
                "true_lps": 0, "true_time": 0.0, "true_binding": ""}  # fmt: skip
    return {
        "rho_true_lower": float(result.lower), "rho_true_upper": float(result.upper),
        "true_status": result.status, "true_lps": int(result.lps), "true_time": float(result.wall_time),
        "true_binding": binding_kinds(result.binding) if result.ok else "",
    }  # fmt: skip


def cone_columns(result: ConeVolumeResult | None) -> dict:
    """The cone-volume columns of a row: ``vol(P′ ∩ C)`` [N³] and its cube root [N] (``None``: none)."""
    if result is None:
        return {"cone_volume": float("nan"), "cone_root": float("nan"), "cone_status": NOT_LABELLED}
    root = get_measure("cone").value(result)
    return {"cone_volume": float(result.volume), "cone_root": root, "cone_status": result.status}


def label_cone(robot: Robot, state: StanceState, cone: ForceCone | None) -> dict:
    """Cone-volume columns of ``state`` for the force cone ``cone`` (``None``: not labelled)."""
    return cone_columns(cone_volume(robot, state, cone) if cone is not None else None)


def best_columns(result: BestForceResult | None, seconds: float = float("nan")) -> dict:
    """The best-force SUF columns of a row: ``ρ_best`` [N], its status and time (``None``: not labelled)."""
    if result is None:
        return {"rho_best": float("nan"), "best_status": NOT_LABELLED, "best_time": float("nan")}
    return {"rho_best": get_measure("best").value(result), "best_status": result.status,
            "best_time": float(seconds)}  # fmt: skip


def label_best(robot: Robot, state: StanceState, label: str) -> dict:
    """ρ_best columns of ``state``'s configuration, contacts, normals and μ when ``label`` carries ρ_best."""
    if not computes(label, "best"):
        return best_columns(None)
    start = time.perf_counter()
    result = best_force_suf(robot, state.q, state.contacts, state.mu, state.normals)
    return best_columns(result, time.perf_counter() - start)


def label_true(robot: Robot, state: StanceState, label: str, tol: float) -> dict:
    """ρ* columns of ``state`` when ``label`` asks for them, else the not-labelled ones."""
    return true_columns(true_suf_of_state(robot, state, tol) if label in TRUE_LABELS else None)


def state_from_row(robot: Robot, row: dict) -> StanceState:
    """The stance state stored in a dataset row (``docs/DATASET.md``); validated by ``make_state``."""
    frames = robot.spec.contact_frames
    full = AllContacts(np.asarray(row["lam"], float), np.asarray(row["contact_mask"], bool),
                       np.asarray(row["normals"], float).reshape(-1, 3))  # fmt: skip
    contacts = full.stance(frames)
    normals = full.stance_normals(frames) if contacts else None
    return make_state(robot, row["q"], row["tau"], full.stance_forces(frames), contacts, row["mu"], normals)
