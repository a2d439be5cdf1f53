"""The rounds of ``suf learn`` (``docs/DESIGN.md`` §7): their measures, when to stop, which ships.

A round's record (:func:`measure_round`) compares its surrogate's plans with the torque and
suf-exact plans of the same fresh instances, by the exact label the surrogate learned.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from datagen.storage import read_dataset
from surrogate.errors import SolverFailed
from training.learning.config import LearnConfig
from trajopt.measures import get_target
from trajopt.reports.tables import markdown_table

SOLVED = ("Solve_Succeeded", "Solved_To_Acceptable_Level")
BELOW_TOL = 1e-6
"""Relative margin by which a surrogate plan's mean exact SUF must fall short of its torque plan's to
count as below torque (the labels' accuracy; equal plans are not below)."""


class NothingToShip(SolverFailed):
    """``suf learn`` ran but no round may be shipped: none was measured, or each planned below torque."""


def measure_round(folder: Path, target: str) -> dict:
    """A round's surrogate judged on its own plans in ``folder`` (exact labels, every knot).

    Share of the exact gain: ``Σ (surrogate − torque) / Σ (suf-exact − torque)`` of the
    per-instance label means, over the instances all three solved.
    """
    measure = get_target(target)
    label, status, kept = measure.value_column, measure.status_column, measure.kept
    df = read_dataset(folder)[0].to_pandas()
    planned = int(df.instance_id.nunique())
    df = df[df.plan_status.isin(SOLVED) & df[status].isin(kept)]
    means = df.groupby(["instance_id", "objective"])[label].mean().unstack()
    for objective in ("torque", "suf-exact", "suf-surrogate"):
        if objective not in means:
            means[objective] = np.nan
    means = means.dropna(subset=["torque", "suf-exact", "suf-surrogate"])
    sur = df[df.objective == "suf-surrogate"]
    err = sur.rho_pred - sur[label]
    gain_exact = float((means["suf-exact"] - means["torque"]).sum())
    margin = BELOW_TOL * means["torque"].abs()
    gain = float((means["suf-surrogate"] - means["torque"]).sum())
    return {
        "planned": planned,
        "instances": int(df.instance_id.nunique()),
        "compared": int(len(means)),
        "knots": int(len(sur)),
        "mean abs(ρ̂−ρ) [N]": float(np.abs(err).mean()) if len(sur) else float("nan"),
        "ρ̂−ρ mean [N]": float(err.mean()) if len(sur) else float("nan"),
        "torque [N]": float(means["torque"].mean()),
        "suf-exact [N]": float(means["suf-exact"].mean()),
        "surrogate [N]": float(means["suf-surrogate"].mean()),
        "share of exact gain": gain / gain_exact if gain_exact > 0 else float("nan"),
        "gain over torque [N]": gain / len(means) if len(means) else float("nan"),
        "below torque": int((means["suf-surrogate"] < means["torque"] - margin).sum()),
    }


def should_stop(rounds: list[dict], cfg: LearnConfig) -> bool:
    """The error on its own plans is small and the realised share stopped rising."""
    if len(rounds) < 2:
        return False
    last, before = rounds[-1], rounds[-2]
    return (last["mean abs(ρ̂−ρ) [N]"] <= cfg.error_tol
            and not last["share of exact gain"] - before["share of exact gain"] >= cfg.rise_tol)  # fmt: skip


def best_round(rounds: list[dict], key: str = "share of exact gain") -> dict:
    """The measured round with the largest ``key`` (the later one on a tie).

    ``key``: the share of the exact gain, or for the cone target (where suf-exact is no
    reference) the realised gain over torque.
    """
    score = [(r[key] if np.isfinite(r[key]) else -np.inf, r["round"]) for r in rounds]
    return rounds[max(range(len(rounds)), key=lambda i: score[i])]


def score_key(target: str) -> str:
    """What ranks rounds: the share of the exact gain, or the gain over torque (no suf-exact reference)."""
    return "share of exact gain" if get_target(target).exact_reference else "gain over torque [N]"


def is_measured(record: dict, target: str) -> bool:
    """The round's own plans were compared (all three objectives solved) and its scores are finite."""
    keys = ("mean abs(ρ̂−ρ) [N]", score_key(target))
    return record.get("compared", 0) >= 1 and all(np.isfinite(record[k]) for k in keys)


def choose_round(rounds: list[dict], target: str, where: Path, below_torque: bool = True) -> dict:
    """The round to ship: the best measured one (:func:`best_round`).

    Unless ``below_torque``, only among the rounds that planned no instance below torque.
    :class:`NothingToShip` says why none can be, and where (``where``) the round checkpoints are.
    """
    measured = [r for r in rounds if is_measured(r, target)]
    if not measured:
        plans = sum(r.get("planned", 0) for r in rounds)
        solved = sum(r.get("compared", 0) for r in rounds)
        raise NothingToShip(
            f"no round was measured: {solved} of the {plans} fresh instances planned by the rounds were "
            "solved by torque, suf-exact and suf-surrogate alike, so nothing was shipped (round checkpoints: "
            f"{where})"
        )
    allowed = measured if below_torque else [r for r in measured if r["below torque"] == 0]
    if not allowed:
        best = best_round(measured, score_key(target))
        counts = ", ".join(f"round {r['round']}: {r['below torque']} of {r['compared']}" for r in measured)
        raise NothingToShip(
            f"every measured round planned below torque on some of its own plans ({counts}); nothing was "
            f"shipped: pass --ship-below-torque to ship round {best['round']} anyway, or find it in "
            f"{where / ('round-' + str(best['round']))}"
        )
    return best_round(allowed, score_key(target))


def rounds_markdown(rounds: list[dict]) -> str:
    """The rounds table."""
    keys = list(rounds[0])
    return markdown_table(keys, [[r[k] for k in keys] for r in rounds])
