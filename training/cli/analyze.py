"""``suf analyze``: robustness views of a saved trajectory (PNG, JSON, HTML)."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from training.cli.common import add_format_option, nonnegative_int
from trajopt.reports.figures import FIGURE_FORMATS
from trajopt.reports.tables import markdown_table

FIGURES = ("suf_true", "limb_lock", "frames", "polytope")
ANALYSIS_FILES = (*(f"{f}.{ext}" for f in FIGURES for ext in FIGURE_FORMATS), "frames.html", "polytope.html",
                  "analysis.json")  # fmt: skip
"""Every file ``suf analyze`` may write into its folder."""


def is_analysis_folder(path: Path) -> bool:
    """``path`` is a folder written by ``suf analyze``: its files only, with ``analysis.json``."""
    names = {p.name for p in Path(path).iterdir()} if Path(path).is_dir() else set()
    return "analysis.json" in names and names <= set(ANALYSIS_FILES)


def frame_list(text: str) -> tuple[str, ...]:
    """``F1,F2,…`` as a tuple of frame names (checked against the robot later)."""
    names = tuple(n.strip() for n in text.split(","))
    if not all(names):
        raise argparse.ArgumentTypeError(f"{text!r} is not a comma-separated list of frame names")
    return names


def cmd_analyze(args: argparse.Namespace) -> int:
    """Robustness views of a saved trajectory: PNGs, JSON and an HTML 3-D view."""
    from surrogate.files import check_replaceable, refuse_inside_output, staged_folder
    from trajopt.reports.analysis import analyse, load_trajectory
    from trajopt.reports.analysis_views import write_analysis

    out = Path(args.out)
    refuse_inside_output(out)
    check_replaceable(out, "robustness analysis", is_analysis_folder, args.overwrite)  # before any work
    robot, traj, note = load_trajectory(args.trajectory, args.robot)
    if note:
        print(note)
    a = analyse(robot, traj, args.frames or (), args.knot)
    with staged_folder(out, "robustness analysis", is_analysis_folder, overwrite=args.overwrite) as staging:
        written = write_analysis(robot, traj, a, staging, args.format)
    paths = {name: out / path.name for name, path in written.items()}
    p = a.polytope
    rows = [
        ("knots", traj.knots),
        ("intervals judged (knots 0 … M−2, each with its τ, λ)", len(a.t)),
        ("affine SUF min / mean [N]", f"{np.nanmin(a.affine):.2f} / {np.nanmean(a.affine):.2f}"),
        (
            "ρ* lower min / mean [N]",
            f"{np.nanmin(a.true_bounds[:, 0]):.2f} / {np.nanmean(a.true_bounds[:, 0]):.2f}",
        ),
    ]
    rows += [(f"limb lock {c}: mean drop", f"{100 * np.nanmean(d):.1f} %") for c, d in a.limb_drop.items()
             if np.isfinite(d).any()]  # fmt: skip
    rows += [(f"affine SUF at {f}: min / mean [N]", f"{np.nanmin(s):.2f} / {np.nanmean(s):.2f}")
             for f, s in a.frame_suf.items() if np.isfinite(s).any()]  # fmt: skip
    smallest = np.linalg.norm(p.points, axis=1).min()
    rows.append((f"F at knot {p.knot}: affine / ρ* / smallest sampled radius [N]",
                 f"{p.rho_affine:.2f} / {p.rho_true:.2f} / {smallest:.2f}"))  # fmt: skip
    print(f"{robot.name} · {traj.task} · {traj.objective}\n")
    print(markdown_table(("quantity", "value"), rows))
    print("\nwritten: " + ", ".join(str(x) for x in paths.values()))
    return 0


def register(sub, bench_sub) -> None:
    """Add ``suf analyze``."""
    p = sub.add_parser("analyze", help="robustness views of a saved trajectory (PNG, JSON, HTML)")
    p.add_argument("trajectory", help="trajectory.npz written by suf plan (or its folder)")
    p.add_argument("--frames", type=frame_list, metavar="F1,F2,...",
                   help="frames of the whole-body view: the SUF at each over the motion "
                   "(default: along the EE's chain, a third, two thirds and the EE)")  # fmt: skip
    p.add_argument(
        "--knot", type=nonnegative_int, help="knot of the force-polytope view (default: smallest affine SUF)"
    )
    p.add_argument(
        "--robot", help="judge with this robot (a name or .toml) instead of the one stored in the file"
    )
    add_format_option(p)
    p.add_argument("--out", required=True, help="output folder (written whole when the analysis is done)")
    p.add_argument("--overwrite", action="store_true", help="replace an analysis already in --out, whole")
    p.set_defaults(func=cmd_analyze, outputs={"out": "folder"})
