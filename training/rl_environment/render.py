"""An RGB stick figure of the robot (matplotlib, no display), for ``render_mode='rgb_array'``."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from trajopt.model.robots import Robot, frame_index
from trajopt.reports.viewer import stick_segments


def stick_figure_rgb(robot: Robot, q: np.ndarray, target: np.ndarray, size: int = 320) -> np.ndarray:
    """(size, size, 3) uint8 image: links, feet, gripper target; a fixed oblique view."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    model, data = robot.model, robot.model.createData()
    pin.framesForwardKinematics(model, data, q)
    frames = [frame_index(model, f) for f in (*robot.spec.contact_frames, robot.spec.ee_frame)]
    fig = Figure(figsize=(size / 80, size / 80), dpi=80)
    canvas = FigureCanvasAgg(fig)
    ax = fig.add_subplot(projection="3d")
    for a, b in stick_segments(model, data, frames):
        ax.plot(*np.c_[a, b], color="0.3", lw=2)
    ax.scatter(*np.asarray(target)[:, None], color="tab:red", s=20)
    centre = data.oMi[1].translation
    for setter, c in zip((ax.set_xlim, ax.set_ylim, ax.set_zlim), centre, strict=True):
        setter(c - 0.8, c + 0.8)
    ax.set_axis_off()
    canvas.draw()
    return np.asarray(canvas.buffer_rgba())[:, :, :3].copy()
