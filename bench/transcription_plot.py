"""The figure of ``suf bench trajopt``: time per chain and per final solve against the knots."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from trajopt.reports.figures import knot_axis, legend_below, plain_log_y, pyplot, save_figure

_OBJECTIVE_COLOURS = {"torque": "#4d4d4d", "suf-exact": "#0072b2", "suf-surrogate": "#d55e00"}
_MODE_STYLES = {"chain": ("o", "-"), "refine": ("s", "--"), "refine, restore": ("^", ":")}


def _series_style(objective: str, mode: str) -> dict:
    """Colour per objective (colour-blind safe), marker and line style per mode (``refine from K``: D -.)."""
    marker, line = _MODE_STYLES.get(mode, ("D", "-.") if mode.startswith("refine from") else ("x", "-"))
    return {"color": _OBJECTIVE_COLOURS.get(objective, "C2"), "marker": marker, "linestyle": line, "ms": 5}


def growth_png(result: dict, path: Path) -> Path:
    """Chain time (log-log) and final-solve iterations against knots; colour: objective, marker: mode."""
    plt = pyplot()
    rows = [r for r in result["rows"] if r.dynamics == "inverse" and np.isfinite(r.suf_mean)]
    tasks = result["tasks"]
    fig, axes = plt.subplots(2, len(tasks), figsize=(4.6 * len(tasks), 7.0), dpi=130, squeeze=False,
                             sharex=True, layout="constrained")  # fmt: skip
    for col, task in enumerate(tasks):
        for objective, mode in sorted({(r.objective, r.mode) for r in rows if r.task == task}):
            sel = sorted((r for r in rows if (r.task, r.objective, r.mode) == (task, objective, mode)),
                         key=lambda r: r.knots)  # fmt: skip
            k, style = [r.knots for r in sel], _series_style(objective, mode)
            axes[0, col].plot(k, [r.chain_time for r in sel], label=f"{objective}, {mode}", **style)
            axes[1, col].plot(k, [r.iterations for r in sel], label=f"{objective}, {mode}", **style)
        plain_log_y(axes[0, col])
        axes[0, col].set_title(task)
        for ax in axes[:, col]:
            knot_axis(ax, result["knots"])
            ax.grid(alpha=0.3)
        axes[1, col].set_xlabel("knots")
    axes[0, 0].set_ylabel("chain IPOPT time [s]")
    axes[1, 0].set_ylabel("IPOPT iterations (final solve)")
    legend_below(fig, axes.ravel(), ncol=3)
    save_figure(fig, path)
    plt.close(fig)
    return path
