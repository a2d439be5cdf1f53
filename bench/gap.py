"""How conservative the affine SUF is: the gap ``(ρ* − ρ_affine)/ρ*`` (``suf bench gap``).

The rows come from datasets labelled with ``--label both`` (DESIGN §3.1 and §3.2 at the
same state). ρ* is its certified lower bound, so every reported gap is itself a lower
bound (within the labelling tolerance). The attribution crosses the kinds of constraints
binding in the affine SOCP with those limiting the worst radial LP of ρ*: where the
affine rule is stopped by friction rows but the free reaction by torque rows, it is the
linear reaction that cannot use the friction cones' room.
"""

from __future__ import annotations

from argparse import Namespace
from pathlib import Path

import numpy as np
import pandas as pd

from bench.report import write_report
from datagen.schema import LABELLED, TRUE_LABELLED
from datagen.storage import read_dataset
from surrogate.errors import UnlabelledDataset
from trajopt.reports.figures import figure_path, pyplot, save_figure
from trajopt.reports.tables import markdown_table

QUANTILES = (0.1, 0.25, 0.5, 0.75, 0.9)


def gap_rows(folders: list[str | Path]) -> pd.DataFrame:
    """Rows of the datasets with both labels converged, and their relative gap ``gap``."""
    frames = []
    for folder in folders:
        table, manifest = read_dataset(Path(folder))
        df = table.to_pandas()
        both = df[df.status.isin(LABELLED) & df.true_status.isin(TRUE_LABELLED) & (df.rho_true_lower > 0)]
        frames.append(both.assign(dataset=str(folder)))
    if not frames or sum(len(f) for f in frames) == 0:
        raise UnlabelledDataset("no row has both labels: label the datasets with suf datagen --label both")
    out = pd.concat(frames, ignore_index=True)
    return out.assign(gap=(out.rho_true_lower - out.rho) / out.rho_true_lower)


def distribution(df: pd.DataFrame) -> pd.DataFrame:
    """Gap quantiles, ρ* LP counts and labelling times per robot and source."""
    rows = []
    for (robot, source), g in df.groupby(["robot", "source"], sort=True):
        q = g.gap.quantile(QUANTILES)
        rows.append({
            "robot": robot, "source": source, "states": len(g),
            **{f"q{int(100 * k)}": 100 * q[k] for k in QUANTILES}, "mean": 100 * g.gap.mean(),
            "ρ_affine median [N]": g.rho.median(), "ρ* median [N]": g.rho_true_lower.median(),
            "LPs median": g.true_lps.median(), "LPs p90": g.true_lps.quantile(0.9),
            "ρ* ms median": 1e3 * g.true_time.median(),
        })  # fmt: skip
    return _rounded(pd.DataFrame(rows))


def attribution(df: pd.DataFrame) -> pd.DataFrame:
    """States and median gap for each pair (affine binding kinds, ρ* binding kinds), per robot."""
    rows = []
    for (robot, a, t), g in df.groupby(["robot", "affine_binding", "true_binding"], sort=True):
        share = 100 * len(g) / (df.robot == robot).sum()
        rows.append({"robot": robot, "affine binds": a, "ρ* binds": t, "states": len(g), "share %": share,
                     "gap median %": 100 * g.gap.median()})  # fmt: skip
    return _rounded(pd.DataFrame(rows).sort_values(["robot", "states"], ascending=[True, False]))


def _rounded(df: pd.DataFrame) -> pd.DataFrame:
    """Numbers to 2 decimals, without a negative zero."""
    numeric = df.select_dtypes("float").columns
    return df.assign(**{c: df[c].round(2) + 0.0 for c in numeric})


GAP_ZERO = 1e-4
"""A robot whose every gap is below this (relative) shows "0 (no gap)" instead of a histogram."""


def histogram(df: pd.DataFrame, path: Path) -> None:
    """One histogram of the gap [%] per robot (share of states per bin), stances and plan knots overlaid.

    A robot without a gap (every state below :data:`GAP_ZERO`) gets its panel's statement instead.
    """
    plt = pyplot()
    robots = sorted(df.robot.unique())
    fig, axes = plt.subplots(1, len(robots), figsize=(5.5 * len(robots), 3.8), dpi=120, squeeze=False,
                             layout="constrained")  # fmt: skip
    for ax, robot in zip(axes[0], robots, strict=True):
        mine = df[df.robot == robot]
        ax.set_title(robot)
        if (mine.gap.abs() < GAP_ZERO).all():
            counts = ", ".join(f"{len(g)} {source}" for source, g in mine.groupby("source"))
            ax.text(0.5, 0.5, f"gap 0 (no gap): ρ* = ρ_affine\nat every state ({counts})", ha="center",
                    va="center", transform=ax.transAxes, fontsize=11)  # fmt: skip
            ax.set(xticks=[], yticks=[])
            continue
        ax.set_xlabel("(ρ* − ρ_affine) / ρ*  [%]")
        ax.set_ylabel("states per bin [%]")
        bins = np.linspace(0, max(1.0, 100 * mine.gap.max()), 41)
        for i, (source, g) in enumerate(mine.groupby("source")):
            weights = np.full(len(g), 100 / len(g))
            ax.hist(100 * g.gap, bins=bins, weights=weights, alpha=0.35, color=f"C{i}")
            ax.hist(100 * g.gap, bins=bins, weights=weights, histtype="step", lw=1.5, color=f"C{i}",
                    label=f"{source} ({len(g)} states)")  # fmt: skip
        ax.grid(alpha=0.3)
        ax.legend(loc="upper right", frameon=False)
    save_figure(fig, path)
    plt.close(fig)


def _table(df: pd.DataFrame) -> str:
    return markdown_table(list(df.columns), df.itertuples(index=False, name=None))


def write_gap(folders: list[str | Path], out: Path) -> str:
    """Write the Markdown report, its JSON and the histogram PNG beside it; returns the Markdown."""
    df = gap_rows(folders)
    dist, attr = distribution(df), attribution(df)
    text = (
        f"Datasets: {', '.join(str(f) for f in folders)}. Gap = (ρ*_lower − ρ_affine)/ρ*_lower in %, "
        "over rows where both labels converged. LPs and ms are those of the labelling run.\n\n"
        + _table(dist)
        + "\n\n## Which constraints make the affine rule conservative\n\n"
        "Binding kinds of the affine SOCP (DESIGN §3.1) against those limiting ρ*'s worst radial LP "
        "(DESIGN §3.2).\n\n" + _table(attr) + f"\n\n![gap histogram]({figure_path(out).name})\n"
    )
    payload = {"datasets": [str(f) for f in folders], "distribution": dist.to_dict("records"),
               "attribution": attr.to_dict("records")}  # fmt: skip
    return write_report(out, "Gap between the true SUF ρ* and the affine SUF", text, payload,
                        figures={".png": lambda path: histogram(df, path)})  # fmt: skip


def run(args: Namespace) -> str:
    """``suf bench gap``: the gap report of the ``--data`` datasets; returns the Markdown written."""
    return write_gap(args.data, Path(args.out))
