"""A self-contained HTML 3-D animation of a trajectory (meshcat's static export).

The robot's visual meshes move knot by knot; a translucent sphere at the EE has a radius
proportional to the exact SUF at that knot. The file opens in a browser with no server.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin

from trajopt.model.robots import Robot, frame_index, nominal_configuration, robots_dir

SPHERE_M_PER_N = 0.002
"""Sphere radius per newton of SUF (60 N → 12 cm)."""


class _Replies:
    """Where meshcat's scene handler puts its replies (a stand-in for its ZMQ socket)."""

    def __init__(self):
        self.last = b""

    def send(self, data: bytes) -> None:
        self.last = data


class OfflineWindow:
    """A meshcat window that keeps the scene in memory, for the static HTML export: no server.

    It feeds every command to meshcat's own scene handler (``ZMQWebSocketBridge.handle_zmq``)
    without its sockets, so the HTML is exactly what meshcat's server would have written.
    """

    def __init__(self):
        from meshcat.servers.tree import SceneTree
        from meshcat.servers.zmqserver import ZMQWebSocketBridge

        self._bridge = ZMQWebSocketBridge.__new__(ZMQWebSocketBridge)  # no __init__: no sockets, no server
        self._bridge.tree = SceneTree()
        self._bridge.websocket_pool = set()
        self._bridge.zmq_socket = self._replies = _Replies()

    def send(self, command) -> None:
        """Apply one meshcat command to the scene."""
        import umsgpack

        data = command.lower()
        self._bridge.handle_zmq([data["type"].encode(), data["path"].encode(), umsgpack.packb(data)])

    def get_scene(self) -> str:
        """The scene as self-contained HTML."""
        self._bridge.handle_zmq([b"get_scene"])
        return self._replies.last.decode("utf-8")


def static_visualizer():
    """A meshcat visualizer that only builds a scene for its static HTML export (no server starts)."""
    import meshcat

    return meshcat.Visualizer(window=OfflineWindow())


def visual_model(robot: Robot) -> tuple[pin.Model, pin.GeometryModel]:
    """The robot's model and visual geometry, reduced like the robot's own model."""
    root = pin.JointModelFreeFlyer() if robot.spec.floating_base else None
    package_dirs = [str(robots_dir().parent.parent)]
    if root is None:
        model, _, visual = pin.buildModelsFromUrdf(str(robot.urdf_path), package_dirs)
    else:
        model, _, visual = pin.buildModelsFromUrdf(str(robot.urdf_path), package_dirs, root)
    if robot.spec.locked_joints:
        q_full = nominal_configuration(robot.spec, model)
        lock = [model.getJointId(n) for n in robot.spec.locked_joints]
        model, (visual,) = pin.buildReducedModel(model, [visual], lock, q_full)
    return model, visual


def stick_segments(
    model: pin.Model, data: pin.Data, frames: list[int]
) -> list[tuple[np.ndarray, np.ndarray]]:
    """Stick-figure segments: parent joint → joint, and parent joint → each named frame."""
    segs = [
        (data.oMi[model.parents[j]].translation, data.oMi[j].translation) for j in range(2, model.njoints)
    ]
    segs += [(data.oMi[model.frames[f].parentJoint].translation, data.oMf[f].translation) for f in frames]
    return segs


def segment_transform(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Transform of meshcat's unit cylinder (along y) onto the segment ``a → b``."""
    d = b - a
    length = float(np.linalg.norm(d))
    T = np.eye(4)
    if length < 1e-9:
        T[:3, :3] *= 1e-6
    else:
        y = d / length
        helper = np.array([1.0, 0, 0]) if abs(y[0]) < 0.9 else np.array([0, 0, 1.0])
        x = np.cross(y, helper)
        x /= np.linalg.norm(x)
        T[:3, :3] = np.column_stack([x, y * length, np.cross(x, y)])
    T[:3, 3] = 0.5 * (a + b)
    return T


def write_animation_html(
    robot: Robot, q: np.ndarray, suf: np.ndarray, dt: float, path: Path, meshes: bool = False
) -> Path:
    """Write ``path`` (HTML); ``q`` is (M, n_q), ``suf`` the SUF per knot (NaN hides the sphere).

    By default the robot is a stick figure (joints and links, about 1 MB of HTML); with
    ``meshes=True`` its visual meshes are embedded (about 100 MB for anymal_kinova).
    """
    import meshcat.geometry as g
    import meshcat.transformations as tf
    from meshcat.animation import Animation

    model, visual = visual_model(robot) if meshes else (robot.model, None)
    data = model.createData()
    vis = static_visualizer()
    frames = [frame_index(model, f) for f in (*robot.spec.contact_frames, robot.spec.ee_frame)]
    viz = None
    if meshes:
        from pinocchio.visualize import MeshcatVisualizer

        viz = MeshcatVisualizer(model, visual, visual)
        viz.initViewer(viewer=vis)
        viz.loadViewerModel()
        vdata = visual.createData()
    else:
        pin.framesForwardKinematics(model, data, q[0])
        link = g.MeshLambertMaterial(color=0x555555)
        for i in range(len(stick_segments(model, data, frames))):
            vis[f"robot/link{i}"].set_object(g.Cylinder(1.0, 0.02), link)
        for f in frames:
            vis[f"robot/{model.frames[f].name}"].set_object(
                g.Sphere(0.03), g.MeshLambertMaterial(color=0xE67E22)
            )
    vis["suf"].set_object(
        g.Sphere(1.0), g.MeshLambertMaterial(color=0x2E86DE, opacity=0.35, transparent=True)
    )
    ee = frame_index(model, robot.spec.ee_frame)
    anim = Animation(default_framerate=max(1, int(round(1.0 / dt))))
    for k, qk in enumerate(q):
        pin.framesForwardKinematics(model, data, qk)
        rho = suf[min(k, len(suf) - 1)] if len(suf) else np.nan
        radius = SPHERE_M_PER_N * rho if np.isfinite(rho) and rho > 0 else 1e-6
        poses = {"suf": tf.translation_matrix(data.oMf[ee].translation) @ tf.scale_matrix(radius)}
        if viz is not None:
            pin.updateGeometryPlacements(model, data, visual, vdata)
            for i, obj in enumerate(visual.geometryObjects):
                poses[viz.getViewerNodeName(obj, pin.GeometryType.VISUAL)] = vdata.oMg[i].homogeneous
        else:
            for i, (a, b) in enumerate(stick_segments(model, data, frames)):
                poses[f"robot/link{i}"] = segment_transform(a, b)
            for f in frames:
                poses[f"robot/{model.frames[f].name}"] = tf.translation_matrix(data.oMf[f].translation)
        if k == 0:  # the still scene shows the first knot
            for name, T in poses.items():
                vis[name].set_transform(T)
        with anim.at_frame(vis, k) as frame:
            for name, T in poses.items():
                frame[name].set_transform(T)
    vis.set_animation(anim, play=True, repetitions=0)
    path.write_text(vis.static_html())
    return path
