"""Files written by ``suf plan``: trajectory (npz), summary (JSON), SUF plot (PNG), 3-D view (HTML).

The npz is :meth:`~trajopt.transcription.trajectory.Trajectory.to_npz` (its keys are listed
in :mod:`trajopt.transcription.trajectory`), with the exact SUF and ρ* bounds of every knot.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from trajopt import __version__
from trajopt.reports.figures import INTERVAL_START_LABEL, check_format, legend_below, pyplot
from trajopt.transcription.judge import Judgement
from trajopt.transcription.solve import TrajOptResult

PLAN_FILES = ("trajectory.npz", "summary.json", "suf.png", "suf.pdf", "suf.svg", "animation.html")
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
        "ipopt_time": result.wall_time,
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
                "ipopt_time": r.wall_time,
                "exact_suf_mean": m,
            }
            for r, m in zip(chain, chain_suf)
        ],  # fmt: skip
        "version": __version__,
    }


_TARGET_NAMES = {"affine": "learned the affine SUF", "": "learned the affine SUF", "true": "learned ρ* lower",
                 "cone": "learned ∛ cone volume", "best": "learned ρ_best"}  # fmt: skip


def band_label(bounds: np.ndarray) -> str:
    """Legend entry of the certified ρ* band, with its widest ``upper − lower`` [N]."""
    width = np.nanmax(bounds[:, 1] - bounds[:, 0]) if np.isfinite(bounds).any() else np.nan
    if not np.isfinite(width):
        shown = "not computed"
    else:
        shown = "width < 0.01 N: lower = upper" if width < 0.005 else f"widest {width:.2f} N"
    return f"certified ρ* band, lower–upper ({shown})"


def suf_band_figure(t: np.ndarray, affine: np.ndarray, bounds: np.ndarray, title: str, path: Path,
                    extra=None) -> Path:  # fmt: skip
    """The affine SUF and ρ*'s certified band (shaded above the grid) over time; ``extra(ax)`` adds curves.

    A panel below shows the band's width ``upper − lower`` per knot, which is often too narrow
    to see at the scale of the SUF.
    """
    plt = pyplot()
    fig, (ax, wax) = plt.subplots(2, 1, figsize=(6.4, 4.9), dpi=130, sharex=True, height_ratios=(4, 1),
                                  layout="constrained")  # fmt: skip
    ax.set_axisbelow(True)
    ax.fill_between(t, bounds[:, 0], bounds[:, 1], color="C2", alpha=0.35, edgecolor="C2", lw=1.2, zorder=2,
                    label=band_label(bounds))  # fmt: skip
    ax.plot(t, affine, "o-", ms=7, mfc="none", color="C0", zorder=3, label="affine SUF ρ (exact, post hoc)")
    ax.plot(t, bounds[:, 0], "s--", ms=3, color="C2", zorder=4, label="true SUF ρ* (certified lower bound)")
    if extra is not None:
        extra(ax)
    ax.set_ylabel("SUF [N]")
    ax.set_title(title, fontsize=10)
    width = np.nan_to_num(bounds[:, 1] - bounds[:, 0], nan=0.0)
    width[width < 1e-9] = 0.0  # rounding of equal bounds
    step = float(np.diff(t).min()) if len(t) > 1 else 1.0
    wax.bar(t, width, width=0.6 * step, color="C2", alpha=0.7)
    wax.set_ylim(0.0, max(0.01, 1.15 * width.max()))
    wax.set_ylabel("ρ* band\nwidth [N]", fontsize=8)
    wax.set_xlabel(INTERVAL_START_LABEL)
    for a in (ax, wax):
        a.grid(alpha=0.3)
    legend_below(fig, [ax], ncol=2)
    fig.savefig(path)
    plt.close(fig)
    return path


def plot_suf(result: TrajOptResult, judgement: Judgement, path: Path) -> Path:
    """The exact SUF, ρ*'s certified band, the surrogate's ρ̂ and the optimiser's ρ (when there) over time."""
    traj = result.trajectory
    t = traj.t[:-1]

    def extra(ax):
        if judgement.prediction is not None:
            label = f"surrogate ρ̂ ({_TARGET_NAMES.get(judgement.target, judgement.target)})"
            ax.plot(t, judgement.prediction, "^:", ms=5, color="C3", zorder=5, label=label)
        if "rho" in result.blocks:
            ax.plot(t, result.blocks["rho"].ravel(), "x--", color="C1", zorder=5, label="optimiser ρ")

    title = f"{traj.robot} · {traj.task} · {result.objective} ({traj.knots} knots)"
    return suf_band_figure(t, judgement.affine, judgement.rho_star, title, path, extra)


def write_outputs(
    chain: list[TrajOptResult],
    judgement: Judgement,
    out: Path,
    chain_suf: list[float],
    html: bool = True,
    meshes: bool = False,
    learned: list[float] | None = None,
    fmt: str = "png",
) -> dict[str, Path]:
    """Write every file of ``suf plan`` into ``out`` (the SUF plot as ``suf.<fmt>``); returns their paths.

    ``out`` is written in place: the CLI passes a staging folder that replaces ``--out`` whole.
    """
    out.mkdir(parents=True, exist_ok=True)
    result = chain[-1]
    traj = result.trajectory.with_results(suf=judgement.affine, suf_true=judgement.rho_star)
    paths = {
        "trajectory": traj.to_npz(out / "trajectory.npz"),
        "plot": plot_suf(result, judgement, out / f"suf.{check_format(fmt)}"),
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
