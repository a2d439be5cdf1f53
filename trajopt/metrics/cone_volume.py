"""The thesis' g_F metric: the volume of the residual force polytope inside a force cone, ``vol(P′ ∩ C)``.

On a fixed base ``P′(q, τ) = {f : |τ − J_e,jᵀ f| ≤ τ_max}`` (the forces the joints can still
resist on top of the motion's torques, DESIGN §3.1). ``C`` is a regular polyhedral cone of
``faces`` planes inscribed in the circular cone of half-angle ``α`` about ``axis``: an
expected push with an uncertain direction. ``P′ ∩ C`` is then a polytope, and its volume is
exact: Qhull's half-space intersection enumerates its vertices and the convex hull of
those gives the volume (``scipy.spatial``; DESIGN §4.1).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import linprog
from scipy.spatial import ConvexHull, HalfspaceIntersection, QhullError

from surrogate.errors import InvalidConfig
from trajopt.model.kinematics import stance_jacobians
from trajopt.model.robots import Robot
from trajopt.model.state import StanceState
from trajopt.suf.validity import torque_tol

MIN_FACES, MAX_FACES = 3, 1024
"""Faces of a label cone: 1,024 inscribe the circular cross-section to 6.3e-6 of its area, (2π/n)²/6."""


@dataclass(frozen=True)
class ForceCone:
    """A polyhedral cone of ``faces`` planes inscribed in the circular cone ``{f : angle(f, axis) ≤ α}``."""

    axis: tuple[float, float, float] = (1.0, 0.0, 0.0)
    half_angle_deg: float = 30.0
    faces: int = 32

    def __post_init__(self) -> None:
        if len(self.axis) != 3 or not np.all(np.isfinite(self.axis)) or not np.linalg.norm(self.axis) > 0:
            raise InvalidConfig(f"cone axis must be 3 finite numbers, not all 0; got {self.axis!r}")
        if not 0 < self.half_angle_deg < 90:
            raise InvalidConfig(f"cone half-angle must be in (0, 90) degrees, got {self.half_angle_deg}")
        if not MIN_FACES <= self.faces <= MAX_FACES:
            raise InvalidConfig(f"a cone has {MIN_FACES} to {MAX_FACES} faces, got {self.faces}")

    def edges(self) -> np.ndarray:
        """(faces, 3) unit edge rays, counter-clockwise about the axis."""
        a = np.asarray(self.axis, float) / np.linalg.norm(self.axis)
        helper = np.array([0.0, 0.0, 1.0]) if abs(a[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
        u = np.cross(helper, a)
        u /= np.linalg.norm(u)
        w = np.cross(a, u)
        alpha = np.radians(self.half_angle_deg)
        phi = 2 * np.pi * np.arange(self.faces) / self.faces
        return np.cos(alpha) * a + np.sin(alpha) * (np.outer(np.cos(phi), u) + np.outer(np.sin(phi), w))

    def halfspaces(self) -> np.ndarray:
        """(faces, 3) inward normals ``n_i`` with the cone ``{f : n_i · f ≥ 0}``."""
        e = self.edges()
        return np.cross(e, np.roll(e, -1, axis=0))

    def as_dict(self) -> dict:
        """JSON-ready form, stored in dataset manifests and checkpoints."""
        return {"axis": list(self.axis), "half_angle_deg": self.half_angle_deg, "faces": self.faces}


@dataclass(frozen=True)
class ConeVolumeResult:
    """``vol(P′ ∩ C)`` [N³] of one state, with its status (``solved``, ``invalid_state``, ``unbounded``)."""

    volume: float
    status: str
    vertices: int = 0

    @property
    def ok(self) -> bool:
        """True when ``volume`` is a computed value."""
        return self.status == "solved"


FLAT_DEPTH = 1e-6
"""[N] An intersection whose deepest point is this close to its boundary is flat: volume 0 (its true
volume is below depth × extent², under 1e-1 N³ here, against 1e4–1e6 N³ for a typical state)."""


def polytope_cone_volume(A: np.ndarray, b: np.ndarray, cone: ForceCone) -> ConeVolumeResult:
    """Volume of ``{f : A f ≤ b} ∩ C``; 0 when the intersection has no interior."""
    n = cone.halfspaces()
    keep = np.linalg.norm(A, axis=1) > 1e-12  # a joint the force cannot load (its column of J is 0)
    G = np.vstack([A[keep], -n])
    h = np.concatenate([b[keep], np.zeros(len(n))])
    # Chebyshev centre: the deepest point, inside both (HiGHS); a box keeps the LP bounded
    norms = np.linalg.norm(G, axis=1)
    lp = linprog(np.r_[0, 0, 0, -1.0], A_ub=np.column_stack([G, norms]), b_ub=h,
                 bounds=[(-1e7, 1e7)] * 3 + [(0, 1e7)], method="highs")  # fmt: skip
    if lp.status != 0:
        return ConeVolumeResult(float("nan"), f"interior LP: {lp.message}")
    if lp.x[3] >= 1e6:
        return ConeVolumeResult(float("inf"), "unbounded")
    if lp.x[3] <= FLAT_DEPTH:
        return ConeVolumeResult(0.0, "solved")
    try:
        points = HalfspaceIntersection(np.column_stack([G, -h]), lp.x[:3]).intersections
        hull = ConvexHull(points)
    except QhullError as exc:
        return ConeVolumeResult(float("nan"), f"qhull_failed: {str(exc).splitlines()[0]}")
    return ConeVolumeResult(float(hull.volume), "solved", len(points))


def cone_volume(robot: Robot, state: StanceState, cone: ForceCone) -> ConeVolumeResult:
    """``vol(P′(q, τ) ∩ C)`` of a fixed-base state (``invalid_state`` beyond a torque limit).

    A torque at its limit (within the SUF's tolerance, :func:`~trajopt.suf.validity.torque_tol`) puts
    the origin on the boundary of P′; the volume is still that of ``P′ ∩ C``, from its Chebyshev centre.
    """
    if robot.spec.floating_base:
        raise InvalidConfig(f"the cone volume is defined for fixed-base robots; {robot.name} has a "
                            "floating base")  # fmt: skip
    if np.any(np.abs(state.tau) > robot.tau_max + torque_tol(robot)):
        return ConeVolumeResult(float("nan"), "invalid_state")
    J = stance_jacobians(robot, robot.model.createData(), state.q, (), robot.spec.ee_frame).J_e
    A = np.vstack([-J.T, J.T])  # τ − Jᵀf ≤ τ_max and −(τ − Jᵀf) ≤ τ_max
    b = np.concatenate([robot.tau_max - state.tau, robot.tau_max + state.tau])
    return polytope_cone_volume(A, np.maximum(b, 0.0), cone)
