"""The exploitation gap, round by round (``suf bench rounds``).

Each round's dataset holds ``suf-surrogate`` plans made with that round's checkpoint and
labelled with the exact SUF. Its ``rho_pred`` column is what the network believed, so the
gap ``ρ̂ − ρ`` on its own optimised trajectories and the realised (exact) SUF come from
the dataset alone. With the same ``--seed`` every round, the instances are the same.
"""

from __future__ import annotations

from argparse import Namespace
from pathlib import Path

import numpy as np

from datagen.storage import read_dataset
from surrogate.errors import InvalidConfig
from trajopt.measures import get_target
from trajopt.reports.tables import markdown_table


def round_row(folder: str | Path, target: str = "affine") -> dict:
    """Realised exact label and prediction error of the surrogate plans in one dataset.

    ``target`` names the label the planning network learned: ``affine`` (``rho``) or
    ``true`` (``rho_true_lower``; the dataset must be labelled ``true`` or ``both``).
    """
    measure = get_target(target)
    label, status, kept = measure.value_column, measure.status_column, measure.kept
    table, manifest = read_dataset(Path(folder))
    df = table.to_pandas()
    if not {"objective", "plan_status", "rho_pred"} <= set(df.columns):
        raise InvalidConfig(f"--data {folder} holds no plan rows (a stance dataset?); suf bench rounds reads "
                            "datasets of suf-surrogate plans, one per round")  # fmt: skip
    sur = df[(df.objective == "suf-surrogate") & df[status].isin(kept)]
    solved = sur[sur.plan_status.isin(("Solve_Succeeded", "Solved_To_Acceptable_Level"))].copy()
    solved["rho"] = solved[label]
    if solved.empty:
        raise InvalidConfig(f"--data {folder} holds no solved suf-surrogate plan with the {target} label: "
                            "nothing to measure the exploitation gap on")  # fmt: skip
    err = solved.rho_pred - solved.rho
    plans = manifest["counts"]["plan_status"]
    return {
        "dataset": str(folder),
        "checkpoint": manifest["config"]["checkpoint"],
        "instances": int(df.instance_id.nunique()),
        "solved plans": sum(v for k, v in plans.items() if k.startswith("suf-surrogate: Solve")),
        "knots": int(len(solved)),
        "exact label mean [N]": float(solved.rho.mean()),
        "predicted mean [N]": float(solved.rho_pred.mean()),
        "ρ̂−ρ mean [N]": float(err.mean()),
        "mean abs(ρ̂−ρ) [N]": float(np.abs(err).mean()),
        "|ρ̂−ρ| max [N]": float(np.abs(err).max()),
    }


def rounds_table(folders: list[str], target: str = "affine") -> str:
    """Markdown table, one row per round."""
    rows = [round_row(f, target) for f in folders]
    header = ("round", *rows[0].keys())
    return markdown_table(header, [(i + 1, *r.values()) for i, r in enumerate(rows)])


def run(args: Namespace) -> str:
    """``suf bench rounds``: the round-by-round table of the ``--data`` datasets, written to ``--out``."""
    from bench.report import write_report

    text = rounds_table(args.data, args.target)
    write_report(args.out, "Exploitation gap by round (`suf bench rounds`)", text + "\n")
    return text
