"""What a row's labels are: the affine SUF (DESIGN §3.1), the true SUF ρ* (DESIGN §3.2), or both.

``--label`` picks which are computed. Columns of a label that is not computed are NaN
with status ``not_labelled`` in a fresh dataset; a relabelled dataset keeps its parent's.
"""

from __future__ import annotations

import numpy as np

from trajopt.model.contacts import AllContacts
from trajopt.model.robots import Robot
from trajopt.model.state import StanceState, make_state
from trajopt.suf.affine import AffineSufResult
from trajopt.suf.rho_star import TrueSufResult, true_suf_of_state
from trajopt.suf.sensitivity import directional_derivatives, random_directions

LABELS = ("affine", "true", "both")
NOT_LABELLED = "not_labelled"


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


def label_true(robot: Robot, state: StanceState, label: str, tol: float) -> dict:
    """ρ* columns of ``state`` when ``label`` asks for them, else the not-labelled ones."""
    return true_columns(true_suf_of_state(robot, state, tol) if label in ("true", "both") else None)


def state_from_row(robot: Robot, row: dict) -> StanceState:
    """The stance state stored in a dataset row (``docs/DATASET.md``); validated by ``make_state``."""
    frames = robot.spec.contact_frames
    full = AllContacts(np.asarray(row["lam"], float), np.asarray(row["contact_mask"], bool),
                       np.asarray(row["normals"], float).reshape(-1, 3))  # fmt: skip
    contacts = full.stance(frames)
    normals = full.stance_normals(frames) if contacts else None
    return make_state(robot, row["q"], row["tau"], full.stance_forces(frames), contacts, row["mu"], normals)
