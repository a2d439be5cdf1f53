"""The generated ``card.md`` of a checkpoint: what it predicts, how it was trained, its metrics."""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from surrogate.checkpoint import CheckpointMeta


def _metric_rows(metrics: dict, prefix: str = "") -> list[str]:
    rows = []
    for k, v in metrics.items():
        if isinstance(v, dict):
            rows += _metric_rows(v, f"{prefix}{k} · ")
        else:
            rows.append(f"| {prefix}{k} | {v:.4g} |" if isinstance(v, float) else f"| {prefix}{k} | {v} |")
    return rows


TARGETS = {
    "affine": "the affine SUF ρ (DESIGN §3.1)",
    "true": "the true SUF ρ*, its certified lower bound (DESIGN §3.2)",
    "cone": "∛vol(P′ ∩ C) [N], the cube root of the thesis' g_F cone volume (DESIGN §4.1)",
    "best": "the best-force SUF ρ_best of the configuration (DESIGN §3.5)",
}
"""Surrogate target → what it predicts (the model card's line; the summaries of :mod:`trajopt.measures`)."""


def _concavity_line(meta: CheckpointMeta) -> str:
    """The card's line on a network concave in some inputs (empty otherwise)."""
    c = meta.config
    if not c.concave_in:
        return ""
    names = meta.features.names()
    listed = ", ".join(names[i] for i in c.concave_in)
    return (f"- concave by construction in {len(c.concave_in)} inputs ({listed}); {c.context} context "
            f"units per hidden layer (DESIGN §7.2)\n")  # fmt: skip


def model_card(meta: CheckpointMeta, weights_sha256: str) -> str:
    """Markdown card of a checkpoint."""
    metrics = "\n".join(_metric_rows(meta.metrics))
    training = "".join(f"- {k}: `{v}`\n" for k, v in meta.training.items()) or "- not recorded\n"
    planning = ", ".join(f"{k} {v}" for k, v in meta.planning.items()) or "mean of the members"
    rounds = ""
    if meta.rounds:
        keys = list(meta.rounds[0])
        cell = lambda v: f"{v:.4g}" if isinstance(v, float) else str(v)  # noqa: E731
        lines = [" | ".join(cell(r.get(k, "")) for k in keys) for r in meta.rounds]
        rounds = ("## Rounds (`suf learn`)\n\n| " + " | ".join(keys) + " |\n|" + "---|" * len(keys) + "\n"
                  + "".join(f"| {line} |\n" for line in lines) + "\n")  # fmt: skip
    return (
        f"# SUF surrogate for `{meta.robot}`\n\n"
        f"- target: `{meta.target}`, {TARGETS.get(meta.target, 'unknown')}\n"
        f"- format: {meta.format}; weights sha256 `{weights_sha256}`\n"
        f"- robot URDF sha256 `{meta.urdf_sha256}`\n"
        f"- dataset manifest sha256 `{meta.dataset_sha256}`\n"
        f"- features: `{meta.features.version}`, {meta.features.dim} inputs\n"
        f"- MLP: hidden {list(meta.config.hidden)}, activation {meta.config.activation}; "
        f"{meta.members} member(s)\n"
        f"{_concavity_line(meta)}"
        f"- planning cost: {planning} (DESIGN §7)\n\n"
        f"## Training\n\n{training}\n{rounds}"
        f"## Metrics (exact `{meta.target}` label vs prediction, newtons)\n\n"
        f"| metric | value |\n|---|---|\n{metrics}\n"
    )
