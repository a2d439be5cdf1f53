"""What a row's labels are: the affine SUF (SPEC §3.1), the true SUF ρ* (SPEC §3.2), or both.

``--label`` picks which are computed. Columns of a label that is not computed are NaN
with status ``not_labelled`` in a fresh dataset; a relabelled dataset keeps its parent's.
"""

from __future__ import annotations

import numpy as np

from trajopt.robots import Robot
from trajopt.state import StanceState, make_state
from trajopt.suf import AffineSufResult
from trajopt.true_suf import TrueSufResult, true_suf_of_state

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
    contacts = tuple(f for f, m in zip(frames, row["contact_mask"], strict=True) if m)
    lam, normals = np.asarray(row["lam"], float), np.asarray(row["normals"], float).reshape(-1, 3)
    rows = [3 * frames.index(c) + r for c in contacts for r in range(3)]
    picked = normals[[frames.index(c) for c in contacts]] if contacts else None
    return make_state(robot, row["q"], row["tau"], lam[rows], contacts, row["mu"], picked)
