"""A self-contained HTML 3-D animation of a trajectory (meshcat's static export).

The robot moves knot by knot; a translucent sphere at the EE (or one at each of several
frames, the whole-body view of ``suf analyze``) has a radius proportional to the exact SUF
at that knot. The file opens in a browser with no server.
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


SPHERE_COLOURS = (0x2E86DE, 0xE67E22, 0x27AE60, 0xC0392B, 0x8E44AD, 0x16A085, 0xD35400, 0x7F8C8D)
"""Colours of the SUF spheres, one per frame in the order given."""


def _sphere_radius(suf: np.ndarray, k: int) -> float:
    """Radius [m] of the SUF sphere at knot ``k`` (the last knot repeats the previous one; NaN hides it)."""
    rho = suf[min(k, len(suf) - 1)] if len(suf) else np.nan
    return SPHERE_M_PER_N * rho if np.isfinite(rho) and rho > 0 else 1e-6


def _add_stick_figure(vis, model: pin.Model, data: pin.Data, q0: np.ndarray, frames: list[int]) -> None:
    """The stick figure's links and frame markers (placed per knot by :func:`_stick_poses`)."""
    import meshcat.geometry as g

    pin.framesForwardKinematics(model, data, q0)
    link = g.MeshLambertMaterial(color=0x555555)
    for i in range(len(stick_segments(model, data, frames))):
        vis[f"robot/link{i}"].set_object(g.Cylinder(1.0, 0.02), link)
    for f in frames:
        vis[f"robot/{model.frames[f].name}"].set_object(g.Sphere(0.03), g.MeshLambertMaterial(color=0xE67E22))


def _stick_poses(model: pin.Model, data: pin.Data, frames: list[int]) -> dict[str, np.ndarray]:
    """The stick figure's node transforms at the configuration of ``data``."""
    import meshcat.transformations as tf

    segments = stick_segments(model, data, frames)
    poses = {f"robot/link{i}": segment_transform(a, b) for i, (a, b) in enumerate(segments)}
    for f in frames:
        poses[f"robot/{model.frames[f].name}"] = tf.translation_matrix(data.oMf[f].translation)
    return poses


def write_animation_html(
    robot: Robot, q: np.ndarray, suf: np.ndarray, dt: float, path: Path, meshes: bool = False,
    frame_suf: dict[str, np.ndarray] | None = None,
) -> Path:  # fmt: skip
    """Write ``path`` (HTML); ``q`` is (M, n_q), ``suf`` the SUF per knot at the EE (NaN hides the sphere).

    ``frame_suf`` (frame → SUF per knot) draws a sphere at each of those frames instead, radius
    :data:`SPHERE_M_PER_N` per newton, colours :data:`SPHERE_COLOURS` in order. By default the
    robot is a stick figure (about 1 MB of HTML); ``meshes=True`` embeds its visual meshes.
    """
    import meshcat.geometry as g
    import meshcat.transformations as tf
    from meshcat.animation import Animation

    model, visual = visual_model(robot) if meshes else (robot.model, None)
    data, vis = model.createData(), static_visualizer()
    frames = [frame_index(model, f) for f in (*robot.spec.contact_frames, robot.spec.ee_frame)]
    spheres = frame_suf if frame_suf else {robot.spec.ee_frame: suf}
    nodes = {name: ("suf" if not frame_suf else f"suf/{name}", frame_index(model, name)) for name in spheres}
    for i, (node, _) in enumerate(nodes.values()):
        colour = SPHERE_COLOURS[i % len(SPHERE_COLOURS)]
        vis[node].set_object(
            g.Sphere(1.0), g.MeshLambertMaterial(color=colour, opacity=0.35, transparent=True)
        )
    if meshes:
        from pinocchio.visualize import MeshcatVisualizer

        viz = MeshcatVisualizer(model, visual, visual)
        viz.initViewer(viewer=vis)
        viz.loadViewerModel()
        vdata = visual.createData()
    else:
        _add_stick_figure(vis, model, data, q[0], frames)
    anim = Animation(default_framerate=max(1, int(round(1.0 / dt))))
    for k, qk in enumerate(q):
        pin.framesForwardKinematics(model, data, qk)
        poses = {node: tf.translation_matrix(data.oMf[fid].translation) @ tf.scale_matrix(
            _sphere_radius(spheres[name], k)) for name, (node, fid) in nodes.items()}  # fmt: skip
        if meshes:
            pin.updateGeometryPlacements(model, data, visual, vdata)
            poses.update({viz.getViewerNodeName(obj, pin.GeometryType.VISUAL): vdata.oMg[i].homogeneous
                          for i, obj in enumerate(visual.geometryObjects)})  # fmt: skip
        else:
            poses.update(_stick_poses(model, data, frames))
        for name, T in poses.items() if k == 0 else ():  # the still scene shows the first knot
            vis[name].set_transform(T)
        with anim.at_frame(vis, k) as frame:
            for name, T in poses.items():
                frame[name].set_transform(T)
    vis.set_animation(anim, play=True, repetitions=0)
    path.write_text(vis.static_html())
    return path
