"""Files of ``suf analyze``: PNG plots, a JSON of the profiles, and an HTML 3-D view of ``F``."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from trajopt.model.robots import Robot, frame_index
from trajopt.reports.analysis import Analysis
from trajopt.reports.figures import INTERVAL_START_LABEL, check_format, legend_below, plain_log_y, pyplot
from trajopt.reports.plan_files import suf_band_figure
from trajopt.reports.viewer import SPHERE_M_PER_N
from trajopt.transcription.trajectory import Trajectory


def _time_plot(draw, ylabel: str, title: str, path: Path, ncol: int = 2) -> Path:
    """A figure of quantities over time, its legend below the axes; ``draw(ax)`` adds the curves."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6.4, 4.0), dpi=130, layout="constrained")
    ax.set_axisbelow(True)
    draw(ax)
    ax.set_xlabel(INTERVAL_START_LABEL)
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3)
    legend_below(fig, [ax], ncol=ncol)
    fig.savefig(path)
    plt.close(fig)
    return path


_MARKERS = "osD^vP*X"


def _line_plot(t, series: dict[str, np.ndarray], ylabel: str, title: str, path: Path) -> Path:
    """One line per series, each with its own marker."""

    def draw(ax):
        for i, (name, y) in enumerate(series.items()):
            ax.plot(t, y, marker=_MARKERS[i % len(_MARKERS)], ms=4, label=name)

    return _time_plot(draw, ylabel, title, path)


def plot_suf_band(a: Analysis, title: str, path: Path) -> Path:
    """Affine SUF and the certified ρ* band over time."""
    return suf_band_figure(a.t, a.affine, a.true_bounds, title, path)


def plot_frames(a: Analysis, title: str, path: Path) -> Path:
    """The affine SUF of a force at each frame over time (log axis when they differ by 5×), minima named."""

    def draw(ax):
        for i, (name, y) in enumerate(a.frame_suf.items()):
            low = int(np.nanargmin(y)) if np.isfinite(y).any() else None
            where = "no finite SUF" if low is None else f"min {y[low]:.1f} N at {a.t[low]:.2f} s"
            ax.plot(a.t, y, marker=_MARKERS[i % len(_MARKERS)], ms=4, label=f"{name} ({where})")
        values = np.array([v for y in a.frame_suf.values() for v in y if np.isfinite(v) and v > 0])
        if values.size and values.max() > 5 * values.min():
            plain_log_y(ax)

    return _time_plot(draw, "affine SUF of a force at the frame [N]", title, path)


def plot_polytope(a: Analysis, path: Path) -> Path:
    """Matplotlib 3-D view of ``F`` at the chosen knot: its hull, the ρ* ball (shaded) and the affine ball.

    The affine ball is a wireframe drawn last, so it stays visible inside the ρ* ball (equal
    radii on a fixed base); a legend names each element and its radius.
    """
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    plt = pyplot()
    p = a.polytope
    fig = plt.figure(figsize=(6.0, 5.6), dpi=130)
    ax = fig.add_subplot(projection="3d", computed_zorder=False)
    ax.plot_trisurf(p.points[:, 0], p.points[:, 1], p.points[:, 2], triangles=p.faces, alpha=0.12,
                    color="C0", edgecolor="C0", linewidth=0.15, zorder=1)  # fmt: skip
    u, v = np.mgrid[0 : 2 * np.pi : 36j, 0 : np.pi : 18j]
    sphere = np.cos(u) * np.sin(v), np.sin(u) * np.sin(v), np.cos(v)
    ax.plot_surface(*(p.rho_true * c for c in sphere), color="C2", alpha=0.35, linewidth=0, zorder=2)
    ax.plot_wireframe(*(p.rho_affine * c for c in sphere), color="C1", linewidth=0.7, rstride=3, cstride=3,
                      zorder=3)  # fmt: skip
    closest = p.points[np.argmin(np.linalg.norm(p.points, axis=1))]
    nearest = float(np.linalg.norm(closest))
    ax.scatter(*closest, color="k", s=18, zorder=4)
    lim = float(np.abs(p.points).max())
    ax.set(xlim=(-lim, lim), ylim=(-lim, lim), zlim=(-lim, lim), xlabel="f_x [N]", ylabel="f_y [N]",
           zlabel="f_z [N]")  # fmt: skip
    ax.set_box_aspect((1, 1, 1))
    handles = [
        Patch(color="C0", alpha=0.3, label=f"force polytope F ({len(p.points)} radial LPs)"),
        Patch(color="C2", alpha=0.5, label=f"ρ* ball, radius {p.rho_true:.1f} N (certified lower)"),
        Line2D([], [], color="C1", lw=1.2, label=f"affine SUF ball, radius {p.rho_affine:.1f} N"),
        Line2D([], [], color="k", marker="o", lw=0, ms=4, label=f"nearest sampled point, {nearest:.1f} N"),
    ]
    fig.legend(handles=handles, loc="lower center", ncol=2, fontsize=7, frameon=False)
    ax.set_title(f"force polytope F at the EE, knot {p.knot}", fontsize=9)
    fig.subplots_adjust(left=0.02, right=0.95, top=0.95, bottom=0.12)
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


def write_analysis(
    robot: Robot, traj: Trajectory, a: Analysis, out: Path, fmt: str = "png"
) -> dict[str, Path]:
    """Write every file into ``out`` (the figures as ``<name>.<fmt>``); returns their paths."""
    from trajopt.reports.viewer import write_animation_html

    out.mkdir(parents=True, exist_ok=True)
    title, ext = f"{robot.name} · {traj.task} · {traj.objective}", check_format(fmt)
    paths = {"suf": plot_suf_band(a, title, out / f"suf_true.{ext}")}
    if a.limb_drop:
        drop = {c: 100 * d for c, d in a.limb_drop.items()}
        paths["limb_lock"] = _line_plot(a.t, drop, "SUF drop when locked [%]", f"limb lock · {title}",
                                        out / f"limb_lock.{ext}")  # fmt: skip
    paths["frames"] = plot_frames(a, f"SUF along the body · {title}", out / f"frames.{ext}")
    paths["frames_html"] = write_animation_html(robot, traj.q, a.affine, traj.step, out / "frames.html",
                                                frame_suf=a.frame_suf)  # fmt: skip
    paths["polytope"] = plot_polytope(a, out / f"polytope.{ext}")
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
