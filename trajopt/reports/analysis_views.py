"""Files of ``suf analyze``: PNG plots, a JSON of the profiles, and an HTML 3-D view of ``F``."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from trajopt.model.robots import Robot, frame_index
from trajopt.reports.analysis import Analysis
from trajopt.reports.viewer import SPHERE_M_PER_N
from trajopt.transcription.trajectory import Trajectory


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _time_plot(draw, ylabel: str, title: str, path: Path) -> Path:
    """A PNG of quantities over time; ``draw(ax)`` adds the curves."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6.4, 3.6), dpi=120)
    draw(ax)
    ax.set_xlabel("time [s]")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


def _line_plot(t, series: dict[str, np.ndarray], ylabel: str, title: str, path: Path) -> Path:
    def draw(ax):
        for name, y in series.items():
            ax.plot(t, y, "o-", ms=3, label=name)

    return _time_plot(draw, ylabel, title, path)


def plot_suf_band(a: Analysis, title: str, path: Path) -> Path:
    """Affine SUF and the certified ρ* band over time."""

    def draw(ax):
        ax.plot(a.t, a.affine, "o-", ms=3, label="affine SUF ρ (DESIGN §3.1)")
        ax.fill_between(a.t, a.true_bounds[:, 0], a.true_bounds[:, 1], color="C2", alpha=0.4)
        ax.plot(a.t, a.true_bounds[:, 0], "s-", ms=3, color="C2", label="true SUF ρ*, certified band (§3.2)")

    return _time_plot(draw, "SUF [N]", title, path)


def plot_polytope(a: Analysis, path: Path) -> Path:
    """Matplotlib 3-D view of ``F`` at the chosen knot with the affine and true balls."""
    plt = _pyplot()
    p = a.polytope
    fig = plt.figure(figsize=(5.5, 5.5), dpi=120)
    ax = fig.add_subplot(projection="3d")
    ax.plot_trisurf(p.points[:, 0], p.points[:, 1], p.points[:, 2], triangles=p.faces, alpha=0.25,
                    color="C0", edgecolor="C0", linewidth=0.2)  # fmt: skip
    u, v = np.mgrid[0 : 2 * np.pi : 30j, 0 : np.pi : 15j]
    for r, color in ((p.rho_affine, "C1"), (p.rho_true, "C2")):
        ax.plot_wireframe(r * np.cos(u) * np.sin(v), r * np.sin(u) * np.sin(v), r * np.cos(v), color=color,
                          linewidth=0.4)  # fmt: skip
    lim = float(np.abs(p.points).max())
    ax.set(xlim=(-lim, lim), ylim=(-lim, lim), zlim=(-lim, lim), xlabel="f_x [N]", ylabel="f_y [N]",
           zlabel="f_z [N]")  # fmt: skip
    balls = f"affine ball {p.rho_affine:.1f} N (orange), ρ* ball {p.rho_true:.1f} N (green)"
    ax.set_title(f"F at knot {p.knot}: {balls}", fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


def polytope_html(robot: Robot, traj: Trajectory, a: Analysis, path: Path) -> Path:
    """Self-contained meshcat HTML: the robot at the knot, ``F`` as a mesh around the EE, both balls.

    Forces are drawn at :data:`~trajopt.reports.viewer.SPHERE_M_PER_N` metres per newton.
    """
    import meshcat.geometry as g
    import meshcat.transformations as tf
    import pinocchio as pin

    from trajopt.reports.viewer import segment_transform, static_visualizer, stick_segments

    p = a.polytope
    model, data = robot.model, robot.model.createData()
    q = traj.q[p.knot]
    pin.framesForwardKinematics(model, data, q)
    frames = [frame_index(model, f) for f in (*robot.spec.contact_frames, robot.spec.ee_frame)]
    vis = static_visualizer()
    link = g.MeshLambertMaterial(color=0x555555)
    for i, (x, y) in enumerate(stick_segments(model, data, frames)):
        vis[f"robot/link{i}"].set_object(g.Cylinder(1.0, 0.02), link)
        vis[f"robot/link{i}"].set_transform(segment_transform(x, y))
    ee = data.oMf[frame_index(model, robot.spec.ee_frame)].translation
    mesh = g.TriangularMeshGeometry(ee + SPHERE_M_PER_N * p.points, p.faces)
    vis["F"].set_object(mesh, g.MeshLambertMaterial(color=0x2E86DE, opacity=0.3, transparent=True))
    for name, r, color in (("affine", p.rho_affine, 0xE67E22), ("true", p.rho_true, 0x27AE60)):
        vis[f"ball_{name}"].set_object(g.Sphere(1.0), g.MeshLambertMaterial(color=color, opacity=0.5,
                                                                           transparent=True))  # fmt: skip
        vis[f"ball_{name}"].set_transform(tf.translation_matrix(ee) @ tf.scale_matrix(SPHERE_M_PER_N * r))
    path.write_text(vis.static_html())
    return path


def write_analysis(robot: Robot, traj: Trajectory, a: Analysis, out: Path) -> dict[str, Path]:
    """Write every file into ``out``; returns their paths."""
    out.mkdir(parents=True, exist_ok=True)
    title = f"{robot.name} · {traj.task} · {traj.objective}"
    paths = {"suf": plot_suf_band(a, title, out / "suf_true.png")}
    if a.limb_drop:
        drop = {c: 100 * d for c, d in a.limb_drop.items()}
        paths["limb_lock"] = _line_plot(a.t, drop, "SUF drop when locked [%]", f"limb lock · {title}",
                                        out / "limb_lock.png")  # fmt: skip
    paths["frames"] = _line_plot(a.t, a.frame_suf, "affine SUF at the frame [N]", f"frames · {title}",
                                 out / "frames.png")  # fmt: skip
    paths["polytope"] = plot_polytope(a, out / "polytope.png")
    paths["polytope_html"] = polytope_html(robot, traj, a, out / "polytope.html")
    p = a.polytope
    payload = {
        "robot": robot.name, "task": traj.task, "objective": traj.objective, "t": a.t.tolist(),
        "affine": a.affine.tolist(), "true_lower": a.true_bounds[:, 0].tolist(),
        "true_upper": a.true_bounds[:, 1].tolist(),
        "limb_drop": {c: d.tolist() for c, d in a.limb_drop.items()},
        "frame_suf": {f: s.tolist() for f, s in a.frame_suf.items()},
        "polytope": {"knot": p.knot, "rho_affine": p.rho_affine, "rho_true": p.rho_true,
                     "directions": len(p.points), "min_radius": float(np.linalg.norm(p.points, axis=1).min()),
                     "points": p.points.tolist()},
    }  # fmt: skip
    (out / "analysis.json").write_text(json.dumps(_nan_null(payload), indent=2) + "\n")
    paths["json"] = out / "analysis.json"
    return paths


def _nan_null(x):
    """The same structure with NaN/inf floats as ``null`` (strict JSON)."""
    if isinstance(x, dict):
        return {k: _nan_null(v) for k, v in x.items()}
    if isinstance(x, list):
        return [_nan_null(v) for v in x]
    return None if isinstance(x, float) and not np.isfinite(x) else x
