"""Files written by ``suf plan``: trajectory (npz), summary (JSON), SUF plot (PNG), 3-D view (HTML).

The npz is :meth:`~trajopt.transcription.trajectory.Trajectory.to_npz` (its keys are listed
in :mod:`trajopt.transcription.trajectory`), with the exact SUF and ρ* bounds of every knot.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from trajopt import __version__
from trajopt.transcription.judge import Judgement
from trajopt.transcription.solve import TrajOptResult

PLAN_FILES = ("trajectory.npz", "summary.json", "suf.png", "animation.html")
"""Every file ``suf plan`` may write into its folder."""


def is_plan_folder(path: Path) -> bool:
    """``path`` is a folder written by ``suf plan``: plan files only, with a trajectory or a summary."""
    names = {p.name for p in Path(path).iterdir()} if Path(path).is_dir() else set()
    return bool(names) and names <= set(PLAN_FILES) and bool(names & {"trajectory.npz", "summary.json"})


SUMMARY_FORMAT = "suf-plan-summary/2"
"""Format of ``summary.json``. 2: the SUF and ρ* statistics nested once each, ``suf`` and ``true_suf``,
each with ``min``, ``mean``, ``max`` (``None`` where no knot has a value) and ``failed_knots``."""


def _stats(stats: dict[str, float], values: np.ndarray) -> dict:
    """``stats`` (min, mean, max of ``values``) with NaN as ``None``, and the knots without a value."""
    finite = {k: float(x) if np.isfinite(x) else None for k, x in stats.items()}
    return {**finite, "failed_knots": int(np.sum(~np.isfinite(values)))}


def summary(chain: list[TrajOptResult], judgement: Judgement, chain_suf: list[float],
            learned: list[float] | None = None) -> dict:  # fmt: skip
    """The JSON summary of the last solve of a chain (``chain_suf``: exact SUF mean of each solve).

    ``learned``: the exact mean of the metric a surrogate learned, per solve, when that is not
    the affine SUF (ρ*, the cone volume, ρ_best); ``below_warm_start`` then compares it.
    """
    result = chain[-1]
    problem = result.problem
    v = judgement.validation
    values = learned if learned is not None else chain_suf
    torque = [m for r, m in zip(chain, values) if r.objective == "torque"]
    judged = judgement.as_dict()
    judged.pop("suf_failed_knots")
    return {
        "format": SUMMARY_FORMAT,
        "below_warm_start": bool(torque and values[-1] < torque[0] and len(chain) > 1),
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
        "max_defect": max(v.dynamics_defect, v.configuration_defect),
        **judged,
        "suf": _stats(judgement.affine_stats, judgement.affine),
        "true_suf": {
            **_stats(judgement.rho_star_stats, judgement.rho_star[:, 0]),
            "bound": "certified lower, docs/DESIGN.md §3.2",
        },
        "chain": [
            {
                "objective": r.objective,
                "knots": r.problem.knots if r.problem is not None else None,
                "status": r.status,
                "iterations": r.iterations,
                "wall_time": r.wall_time,
                "exact_suf_mean": m,
            }
            for r, m in zip(chain, chain_suf)
        ],  # fmt: skip
        "version": __version__,
    }


def plot_suf(result: TrajOptResult, judgement: Judgement, path: Path) -> Path:
    """PNG of the exact SUF and ρ* band over time (and the optimiser's ρ for ``suf-exact``)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    traj, bounds = result.trajectory, judgement.rho_star
    t = traj.t[:-1]
    fig, ax = plt.subplots(figsize=(6.4, 3.6), dpi=120)
    ax.plot(t, judgement.affine, "o-", label="affine SUF ρ (post hoc)")
    ax.fill_between(t, bounds[:, 0], bounds[:, 1], color="C2", alpha=0.4)
    ax.plot(t, bounds[:, 0], "s-", color="C2", ms=3, label="true SUF ρ* (certified band)")
    if "rho" in result.blocks:
        ax.plot(t, result.blocks["rho"].ravel(), "x--", label="optimiser ρ")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("SUF [N]")
    ax.set_title(f"{traj.robot} · {traj.task} · {result.objective} ({traj.knots} knots)")
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


def write_outputs(
    chain: list[TrajOptResult],
    judgement: Judgement,
    out: Path,
    chain_suf: list[float],
    html: bool = True,
    meshes: bool = False,
    learned: list[float] | None = None,
) -> dict[str, Path]:
    """Write every file of ``suf plan`` into ``out``; returns their paths.

    ``out`` is written in place: the CLI passes a staging folder that replaces ``--out`` whole.
    """
    out.mkdir(parents=True, exist_ok=True)
    result = chain[-1]
    traj = result.trajectory.with_results(suf=judgement.affine, suf_true=judgement.rho_star)
    paths = {
        "trajectory": traj.to_npz(out / "trajectory.npz"),
        "plot": plot_suf(result, judgement, out / "suf.png"),
    }
    (out / "summary.json").write_text(
        json.dumps(summary(chain, judgement, chain_suf, learned), indent=2) + "\n"
    )
    paths["summary"] = out / "summary.json"
    if html:
        from trajopt.reports.viewer import write_animation_html

        paths["animation"] = write_animation_html(result.problem.robot, traj.q, judgement.affine, traj.step,
                                                  out / "animation.html", meshes)  # fmt: skip
    return paths
