"""Files written by ``suf plan``: trajectory (npz), summary (JSON), SUF plot (PNG), 3-D view (HTML).

``trajectory.npz`` arrays (M knots, times ``t = k h``):

============== ============= ===========================================================
key            shape         meaning
============== ============= ===========================================================
``t``          (M,)          time [s]
``q``          (M, n_q)      Pinocchio configuration (free-flyer: xyz, quaternion xyzw)
``v``          (M, n_v)      Pinocchio velocity (base linear/angular in the base frame)
``tau``        (M−1, n_j)    joint torques [N·m] on each interval
``lam``        (M−1, 3 n_c)  world-frame contact forces [N], every contact frame, 0 if swinging
``stance``     (M−1, n_c)    1 where the contact is in stance
``suf``        (M−1,)        exact affine SUF [N] at each knot, post hoc (SPEC §3.1)
``suf_true``   (M−1, 2)      certified lower, upper bounds of the true SUF ρ* [N] (SPEC §3.2)
``rho_opt``    (M−1,)        the optimiser's internal ρ (``suf-exact`` only, else NaN)
``contacts``   (n_c,)        contact frame names
``normals``    (M−1, n_c, 3) contact normals (world frame)
``mu``         ()            friction coefficient
``robot``      ()            robot name; ``task``, ``objective`` likewise
============== ============= ===========================================================
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from trajopt import __version__
from trajopt.problem import TrajOptProblem
from trajopt.transcription import TrajOptResult
from trajopt.validation import Validation


def write_trajectory(
    problem: TrajOptProblem,
    result: TrajOptResult,
    validation: Validation,
    true_bounds: np.ndarray,
    path: Path,
) -> Path:
    """Write the npz documented above (``true_bounds``: (M−1, 2) ρ* bounds)."""
    M, contacts = problem.knots, problem.robot.spec.contact_frames
    traj = result.trajectory
    stance = np.array([[c in problem.stance(k) for c in contacts] for k in range(M - 1)], dtype=np.int8)
    rho_opt = traj["rho"].ravel() if "rho" in traj else np.full(M - 1, np.nan)
    normals = np.tile(problem.normals[:1], (M - 1, len(contacts), 1)) if contacts else np.zeros((M - 1, 0, 3))
    np.savez(
        path, t=np.arange(M) * problem.task.step, q=traj["q"].T, v=traj["v"].T, tau=traj["tau"].T,
        lam=traj["lam"].T, stance=stance.reshape(M - 1, len(contacts)), suf=validation.suf,
        suf_true=true_bounds, rho_opt=rho_opt, contacts=np.array(contacts, dtype=str), normals=normals,
        mu=np.float64(problem.mu), robot=problem.robot.name, task=problem.task.name,
        objective=result.objective,
    )  # fmt: skip
    return path


def summary(
    problem: TrajOptProblem,
    chain: list[TrajOptResult],
    validation: Validation,
    chain_suf: list[float],
    true_bounds: np.ndarray,
) -> dict:
    """The JSON summary of the last solve of a chain (``chain_suf``: exact SUF mean of each solve)."""
    result = chain[-1]
    lower = true_bounds[:, 0]
    ok = lower[np.isfinite(lower)]
    return {
        "robot": problem.robot.name,
        "urdf_sha256": problem.robot.urdf_sha256,
        "task": problem.task.name,
        "objective": result.objective,
        "dynamics": problem.dynamics,
        "knots": problem.knots,
        "duration": problem.task.duration,
        "status": result.status,
        "success": result.success,
        "iterations": result.iterations,
        "wall_time": result.wall_time,
        "setup_time": result.setup_time,
        "time_per_iteration": result.time_per_iteration,
        "cost": result.cost,
        "max_defect": max(validation.dynamics_defect, validation.configuration_defect),
        "validation": validation.as_dict(),
        "suf_min": validation.suf_stats["min"],
        "suf_mean": validation.suf_stats["mean"],
        "suf_max": validation.suf_stats["max"],
        "true_suf": {
            "min": float(ok.min()) if ok.size else None,
            "mean": float(ok.mean()) if ok.size else None,
            "failed_knots": int(lower.size - ok.size),
            "bound": "certified lower, SPEC §3.2",
        },
        "chain": [
            {
                "objective": r.objective,
                "status": r.status,
                "iterations": r.iterations,
                "wall_time": r.wall_time,
            }
            for r in chain
        ],
        "version": __version__,
    }


def plot_suf(
    problem: TrajOptProblem,
    result: TrajOptResult,
    validation: Validation,
    true_bounds: np.ndarray,
    path: Path,
) -> Path:
    """PNG of the exact SUF and ρ* band over time (and the optimiser's ρ for ``suf-exact``)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = np.arange(problem.knots - 1) * problem.task.step
    fig, ax = plt.subplots(figsize=(6.4, 3.6), dpi=120)
    ax.plot(t, validation.suf, "o-", label="affine SUF ρ (post hoc)")
    ax.fill_between(t, true_bounds[:, 0], true_bounds[:, 1], color="C2", alpha=0.4)
    ax.plot(t, true_bounds[:, 0], "s-", color="C2", ms=3, label="true SUF ρ* (certified band)")
    if "rho" in result.trajectory:
        ax.plot(t, result.trajectory["rho"].ravel(), "x--", label="optimiser ρ")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("SUF [N]")
    ax.set_title(f"{problem.robot.name} · {problem.task.name} · {result.objective} ({problem.knots} knots)")
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


def write_outputs(
    problem: TrajOptProblem,
    chain: list[TrajOptResult],
    validation: Validation,
    out: Path,
    chain_suf: list[float],
    true_bounds: np.ndarray,
    html: bool = True,
    meshes: bool = False,
) -> dict[str, Path]:
    """Write every file of ``suf plan`` into ``out``; returns their paths."""
    out.mkdir(parents=True, exist_ok=True)
    result = chain[-1]
    paths = {
        "trajectory": write_trajectory(problem, result, validation, true_bounds, out / "trajectory.npz"),
        "plot": plot_suf(problem, result, validation, true_bounds, out / "suf.png"),
    }
    (out / "summary.json").write_text(
        json.dumps(summary(problem, chain, validation, chain_suf, true_bounds), indent=2) + "\n"
    )
    paths["summary"] = out / "summary.json"
    if html:
        from trajopt.viewer import write_animation_html

        paths["animation"] = write_animation_html(
            problem.robot,
            result.trajectory["q"].T,
            validation.suf,
            problem.task.step,
            out / "animation.html",
            meshes,
        )
    return paths
