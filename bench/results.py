"""``suf bench results``: ``docs/RESULTS.md`` assembled from the tables the other benchmarks wrote.

Nothing here measures: each section is a file under ``bench/`` (or a shipped card) with
the command that writes it, so the page says what the last run of each benchmark found.
A missing file is listed as not run, never filled in.
"""

from __future__ import annotations

from argparse import Namespace
from dataclasses import dataclass
from pathlib import Path

from bench.report import write_report
from surrogate.errors import InvalidConfig


@dataclass(frozen=True)
class Section:
    """One part of the results page: a title, the file holding it, the command that writes it."""

    title: str
    source: str
    command: str
    note: str = ""


SECTIONS = (
    Section("Affine-SUF solver", "bench/suf.md", "suf bench suf --overwrite --out bench/suf.md"),
    Section("True SUF ρ*", "bench/true_suf-anymal_kinova.md",
            "suf bench true-suf --overwrite --robot anymal_kinova --states 500 "
            "--out bench/true_suf-anymal_kinova.md"),
    Section("Gap between ρ* and the affine SUF", "bench/gap.md", "make gap"),
    Section("Vertex rule per state: anymal_kinova", "bench/vertex-anymal_kinova.md", "make vertex"),
    Section("Vertex rule per state: panda", "bench/vertex-panda.md", "make vertex"),
    Section("Trajectory optimisation and its growth with the horizon", "bench/trajopt.md",
            "suf bench trajopt --overwrite --out bench/trajopt.md"),
    Section("Levers against the iteration growth: pick-place", "bench/levers-pick-place.md",
            "suf bench levers --overwrite --tasks pick-place --without 'squared, variable scaling' "
            "'1e-2, variable scaling' --out bench/levers-pick-place.md"),
    Section("Levers against the iteration growth: hand-wheel", "bench/levers-hand-wheel.md",
            "suf bench levers --overwrite --tasks hand-wheel --out bench/levers-hand-wheel.md"),
    Section("Growth with the horizon: the learned cost concave in the torques and forces",
            "bench/trajopt-concave.md", "make concave-checkpoint",
            "suf-surrogate with checkpoints/anymal_kinova-concave (κ = 0; DESIGN §7.2)."),
    Section("Held-out instances: the concave learned cost", "bench/compare-concave-anymal_kinova.md",
            "make concave-checkpoint"),
    Section("Held-out instances: the default learned cost, the same run",
            "bench/compare-default-anymal_kinova.md", "make concave-checkpoint"),
    Section("suf learn rounds: anymal_kinova concave in the torques and forces",
            "checkpoints/anymal_kinova-concave/rounds.md", "make concave-checkpoint"),
    Section("Per-knot functions: set-up and evaluation, expanded vs compiled", "bench/speed.md",
            "make speed"),
    Section("Surrogate planner speed: reduced and lifted forms", "bench/surrogate_speed.md",
            "make surrogate-speed"),
    Section("Surrogate planner against the exact formulation: anymal_kinova",
            "bench/compare-anymal_kinova.md",
            "suf bench compare --overwrite --robot anymal_kinova --out bench/compare-anymal_kinova.md"),
    Section("Surrogate planner against the exact formulation: panda", "bench/compare-panda.md",
            "suf bench compare --overwrite --robot panda --out bench/compare-panda.md"),
    Section("Planning for ρ*: suf-vertex against the learned ρ* planner (anymal_kinova)",
            "bench/compare-true-anymal_kinova.md", "make compare-true"),
    Section("The thesis' chapter 3: objectives g_A–g_F on panda", "bench/chapter3.md", "make chapter3",
            "g_F plans with the learned cone-volume surrogates (make cone-checkpoints)."),
    Section("Fidelity ablation: anymal_kinova", "bench/ablation-anymal_kinova.md", "make ablation"),
    Section("Fidelity ablation: panda (training variants)", "bench/ablation-panda.md", "make ablation"),
    Section("suf learn rounds: anymal_kinova (shipped)", "checkpoints/anymal_kinova/rounds.md",
            "make checkpoints", "Round r is measured on fresh task instances planned with it."),
    Section("suf learn rounds: panda (shipped)", "checkpoints/panda/rounds.md", "make checkpoints"),
    Section("suf learn on a robot given only as a spec file (B1 + Z1)", "bench/learn-b1_z1.md",
            "make b1_z1"),
    Section("The spec-file robot's surrogate on held-out tasks (B1 + Z1)", "bench/compare-b1_z1.md",
            "make b1_z1"),
    Section("suf learn rounds: anymal_kinova ρ* surrogate (shipped)",
            "checkpoints/anymal_kinova-true/rounds.md",
            "make true-checkpoints", "Target ρ*; share of suf-exact's ρ* gain on fresh instances."),
    Section("suf learn rounds: panda cone-volume surrogate (shipped, g_F)",
            "checkpoints/panda-cone/rounds.md", "make cone-checkpoints"),
    Section("suf learn rounds: panda with 2 kg, cone-volume surrogate (shipped, g_F)",
            "checkpoints/panda-2kg-cone/rounds.md", "make cone-checkpoints"),
    Section("Shipped surrogate anymal_kinova", "checkpoints/anymal_kinova/card.md", "make checkpoints"),
    Section("Shipped surrogate panda", "checkpoints/panda/card.md", "make checkpoints"),
    Section("Shipped ρ* surrogate anymal_kinova", "checkpoints/anymal_kinova-true/card.md",
            "make true-checkpoints"),
    Section("Shipped ρ* surrogate panda", "checkpoints/panda-true/card.md", "make true-checkpoints"),
    Section("RL environment step by part", "bench/rl_step.md", "suf rl bench --overwrite --steps 300"),
    Section("suf learn rounds: anymal_kinova ρ_best surrogate (shipped, RobustStance-v1)",
            "checkpoints/anymal_kinova-best/rounds.md", "make best-checkpoint"),
    Section("RL policy on suf/RobustStance-v1", "checkpoints/rl-ppo-v1/eval.md", "make rl-v1",
            "Learning curves of PPO and SAC, 3 seeds each: bench/rl_v1_curves.png and .csv."),
)  # fmt: skip


def _body(text: str) -> str:
    """The file without its first heading, its other headings one level down."""
    lines = text.strip().splitlines()
    if lines and lines[0].startswith("# "):
        lines = lines[1:]
    return "\n".join("#" + line if line.startswith("## ") else line for line in lines).strip()


def results_page(root: Path, sections=SECTIONS) -> str:
    """The Markdown of ``docs/RESULTS.md`` from the files under ``root``."""
    parts = [
        "# Results of the last benchmark runs\n",
        "Generated by `suf bench results` from the files named in each section; do not edit by hand. "
        "Each section says which command wrote its numbers. Timings are from the machine that ran that "
        "command (a shared 2-core VM unless the file says otherwise): compare them as ratios within one "
        "table. Every SUF reported for a trajectory is the exact one, computed after the optimisation at "
        "every knot (docs/DESIGN.md §4).\n",
    ]
    for s in sections:
        path = root / s.source
        parts.append(f"## {s.title}\n")
        parts.append(f"Written by `{s.command}` to `{s.source}`." + (f" {s.note}" if s.note else "") + "\n")
        parts.append(_body(path.read_text()) + "\n" if path.is_file() else "_Not run yet._\n")
    return "\n".join(parts)


def write_results(root: Path, out: Path) -> Path:
    """Write the page; returns its path. ``root`` must hold the benchmarks' ``bench/`` folder."""
    if not root.is_dir():
        raise InvalidConfig(f"--root {root} does not exist or is not a folder")
    if not (root / "bench").is_dir():
        raise InvalidConfig(f"--root {root} holds no bench/ folder: it is not the project folder the "
                            "benchmarks wrote into")  # fmt: skip
    write_report(out, None, results_page(root))
    return out


def run(args: Namespace) -> str:
    """``suf bench results``: write ``--out`` from the files under ``--root``; nothing to print."""
    write_results(Path(args.root), Path(args.out))
    return ""
