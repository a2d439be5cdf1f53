"""Shipping a ``suf learn`` run: the measured round :func:`choose_round` picks, with its rounds' card."""

from __future__ import annotations

import dataclasses
import shutil
from pathlib import Path
from typing import TYPE_CHECKING

from surrogate.checkpoint import load_ensemble, save_checkpoint
from surrogate.files import staged_folder
from surrogate.manifest import is_checkpoint_folder
from training.learning.rounds import choose_round, rounds_markdown
from trajopt.measures import get_target

if TYPE_CHECKING:
    from training.learning.learn import LearnRun


def ship(run: LearnRun, rounds: list[dict], out: Path, overwrite: bool = False,
         below_torque: bool = True) -> dict:  # fmt: skip
    """Write the round :func:`choose_round` picks to ``out`` (replaced whole); the card lists every round."""
    chosen = choose_round(rounds, run.cfg.target, run.work, below_torque)
    source = run.checkpoint(chosen["round"])
    models, meta, trust = load_ensemble(source)
    records = [{**r, "shipped": r["round"] == chosen["round"]} for r in rounds]
    training = {**meta.training, "learn": {"work": str(run.work), "config": run.cfg.as_dict(),
                                           "shipped round": chosen["round"]}}  # fmt: skip
    meta = dataclasses.replace(meta, rounds=records, training=training)
    with staged_folder(out, "checkpoint", is_checkpoint_folder, overwrite) as stage:
        save_checkpoint(stage, models, meta, trust)
        shutil.copy(source / "parity.png", stage / "parity.png")
        summary = learn_summary(run, chosen) + "\n\n" + rounds_markdown(records) + "\n"
        (stage / "rounds.md").write_text(summary)
    return chosen


def learn_summary(run: LearnRun, chosen: dict) -> str:
    """What ran, how long its steps took, and what was shipped (the head of ``rounds.md``)."""
    steps = {k: v for k, v in run.steps.items() if isinstance(v, dict) and "seconds" in v}
    total = sum(v["seconds"] for v in steps.values()) / 60
    times = ", ".join(f"{k} {v['seconds'] / 60:.1f}" for k, v in steps.items())
    cfg = run.cfg
    exact = get_target(cfg.target).exact_reference
    realised = (f"share of the exact gain {100 * chosen['share of exact gain']:.0f} %" if exact
                else f"gain of ∛vol over torque {chosen['gain over torque [N]']:.2f} N")  # fmt: skip
    return (
        f"`suf learn` of `{cfg.robot}` (target {cfg.target}): {cfg.stances} stances, {cfg.plans} plan "
        f"instances, {cfg.round_plans} fresh instances per round, {cfg.members} networks, κ {cfg.kappa}, "
        f"β {cfg.trust_weight}, plan-row weight {cfg.plan_weight}, seed {cfg.seed}. Finished steps took "
        f"{total:.1f} min in all ({times} min). Shipped: round {chosen['round']}, {realised}, "
        "|ρ̂ − ρ| on its own plans "
        f"{chosen['mean abs(ρ̂−ρ) [N]']:.2f} N, {chosen['below torque']} of {chosen['compared']} plans "
        "below torque. Round r's row is measured on the fresh instances of round r + 1's dataset."
    )
