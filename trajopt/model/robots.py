"""Robot specs and models loaded from example-robot-data (DESIGN §1).

A :class:`RobotSpec` is plain data (registered here, or read from a user's TOML file);
:func:`load_robot` turns it into a :class:`Robot`: the Pinocchio model plus the resolved
nominal configuration, torque limits and frame ids. Pinocchio ``Data`` is never stored:
callers create it with ``robot.model.createData()``.
"""

from __future__ import annotations

import hashlib
import importlib.metadata
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from types import MappingProxyType

import numpy as np
import pinocchio as pin

from surrogate.errors import FrameNotFound, InvalidRobotSpec, UnknownRobot


def robots_dir() -> Path:
    """Folder of the robot descriptions inside the installed example-robot-data package."""
    dist = importlib.metadata.distribution("example-robot-data")
    return Path(str(dist.locate_file("cmeel.prefix/share/example-robot-data/robots")))


@dataclass(frozen=True)
class RobotSpec:
    """Everything needed to build a robot model; no code, so it can come from TOML."""

    name: str
    urdf: str
    """URDF path relative to example-robot-data's ``robots/`` folder, or absolute."""
    floating_base: bool
    ee_frame: str
    contact_frames: tuple[str, ...] = ()
    srdf: str | None = None
    """SRDF holding the nominal ``group_state`` (same path rules as ``urdf``)."""
    srdf_state: str | None = None
    nominal: Mapping[str, float] = field(default_factory=dict)
    """Joint values applied on top of the SRDF state (or of the neutral configuration)."""
    base_pose: tuple[float, ...] | None = None
    """Floating base only: ``x y z qx qy qz qw``; overrides the SRDF ``root_joint``."""
    torque_limits: Mapping[str, float] = field(default_factory=dict)
    """Symmetric limits |tau| <= value per joint, overriding the URDF ``effort``."""
    locked_joints: tuple[str, ...] = ()
    """Joints frozen at their nominal value (for example gripper fingers)."""
    friction: float = 0.7

    def __post_init__(self) -> None:
        if not self.friction > 0:
            raise InvalidRobotSpec(f"{self.name}: friction must be > 0, got {self.friction}")
        if self.floating_base and not self.contact_frames:
            raise InvalidRobotSpec(f"{self.name}: a floating-base robot needs contact_frames")
        if self.base_pose is not None and len(self.base_pose) != 7:
            raise InvalidRobotSpec(f"{self.name}: base_pose needs 7 numbers (xyz + quat xyzw)")
        if (self.srdf is None) != (self.srdf_state is None):
            raise InvalidRobotSpec(f"{self.name}: give both srdf and srdf_state, or neither")


REGISTERED: Mapping[str, RobotSpec] = MappingProxyType(
    {
        "anymal_kinova": RobotSpec(
            name="anymal_kinova",
            urdf="anymal_b_simple_description/robots/anymal-kinova.urdf",
            floating_base=True,
            contact_frames=("LF_FOOT", "LH_FOOT", "RF_FOOT", "RH_FOOT"),
            ee_frame="j2s6s200_end_effector",
            srdf="anymal_b_simple_description/srdf/anymal-kinova.srdf",
            srdf_state="standing_with_arm_up",
        ),
        "panda": RobotSpec(
            name="panda",
            urdf="panda_description/urdf/panda.urdf",
            floating_base=False,
            ee_frame="panda_hand_tcp",
            srdf="panda_description/srdf/panda.srdf",
            srdf_state="default",
            locked_joints=("panda_finger_joint1", "panda_finger_joint2"),
        ),
    }
)
DEFAULT_ROBOT = "anymal_kinova"


def spec_from_toml(path: str | Path) -> RobotSpec:
    """Read a :class:`RobotSpec` from a TOML file (see ``robots/example_anymal_kinova.toml``)."""
    path = Path(path)
    try:
        raw = tomllib.loads(path.read_text())
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise InvalidRobotSpec(f"cannot read robot spec {path}: {exc}") from exc
    allowed = set(RobotSpec.__dataclass_fields__)
    unknown = set(raw) - allowed
    if unknown:
        raise InvalidRobotSpec(f"{path}: unknown keys {sorted(unknown)}; allowed keys: {sorted(allowed)}")
    raw.setdefault("name", path.stem)
    for key in ("contact_frames", "locked_joints", "base_pose"):
        if key in raw:
            raw[key] = tuple(raw[key])
    base = raw.get("floating_base")
    if not isinstance(base, bool):
        raise InvalidRobotSpec(f"{path}: floating_base must be true or false")
    for key in ("urdf", "ee_frame"):
        if not isinstance(raw.get(key), str):
            raise InvalidRobotSpec(f"{path}: {key} (a string) is required")
    return RobotSpec(**raw)


def resolve_spec(name_or_path: str | Path | RobotSpec) -> RobotSpec:
    """A registered name, a path to a ``.toml`` spec, or a spec itself."""
    if isinstance(name_or_path, RobotSpec):
        return name_or_path
    key = str(name_or_path)
    if key in REGISTERED:
        return REGISTERED[key]
    if key.endswith(".toml"):
        if not Path(key).is_file():
            raise InvalidRobotSpec(f"robot spec file {key} does not exist")
        return spec_from_toml(key)
    raise UnknownRobot(key, REGISTERED)


def _resource(rel_or_abs: str) -> Path:
    path = Path(rel_or_abs)
    if not path.is_absolute():
        path = robots_dir() / path
    if not path.is_file():
        raise InvalidRobotSpec(f"file {path} not found (relative paths are under {robots_dir()})")
    return path


@dataclass(frozen=True, eq=False)
class Robot:
    """A loaded robot: Pinocchio model plus resolved limits, nominal state and frame ids."""

    spec: RobotSpec
    model: pin.Model
    urdf_path: Path
    q_nominal: np.ndarray
    tau_max: np.ndarray
    """Symmetric torque limits of the actuated joints: ``-tau_max <= tau <= tau_max``."""

    @property
    def name(self) -> str:
        """Spec name."""
        return self.spec.name

    @property
    def n_base(self) -> int:
        """Unactuated velocity coordinates: 6 for a floating base, else 0."""
        return 6 if self.spec.floating_base else 0

    @property
    def nj(self) -> int:
        """Number of actuated joints (velocity coordinates after the base)."""
        return self.model.nv - self.n_base

    @property
    def tau_min(self) -> np.ndarray:
        """Lower torque limits."""
        return -self.tau_max

    @cached_property
    def actuated_joint_names(self) -> tuple[str, ...]:
        """Name of the joint of each actuated velocity coordinate, in ``tau`` order."""
        names = []
        for jid in range(1, self.model.njoints):
            joint = self.model.joints[jid]
            if joint.idx_v >= self.n_base:
                names.extend([self.model.names[jid]] * joint.nv)
        return tuple(names)

    @cached_property
    def urdf_sha256(self) -> str:
        """Hash of the URDF file, for provenance in datasets and checkpoints."""
        return hashlib.sha256(self.urdf_path.read_bytes()).hexdigest()

    @cached_property
    def total_mass(self) -> float:
        """Sum of the link masses [kg]."""
        return float(sum(inertia.mass for inertia in self.model.inertias))

    def frame_id(self, name: str, role: str = "frame") -> int:
        """Pinocchio id of a frame; raises :class:`FrameNotFound` listing valid names."""
        if not self.model.existFrame(name):
            raise FrameNotFound(name, [f.name for f in self.model.frames], role)
        return self.model.getFrameId(name)

    def check_contacts(self, contacts: tuple[str, ...]) -> tuple[str, ...]:
        """Validate a contact subset: each must be one of the spec's contact frames."""
        for name in contacts:
            if name not in self.spec.contact_frames:
                raise FrameNotFound(name, self.spec.contact_frames, "contact frame")
        if len(set(contacts)) != len(contacts):
            raise InvalidRobotSpec(f"contact frames repeated: {contacts}")
        return tuple(contacts)

    def limb_joints(self, frame: str) -> tuple[int, ...]:
        """Indices (into ``tau``) of the actuated joints on the chain from the base to ``frame``."""
        parent = self.model.frames[self.frame_id(frame)].parentJoint
        idx = []
        for jid in self.model.supports[parent].tolist():
            joint = self.model.joints[jid]
            if jid > 0 and joint.idx_v >= self.n_base:
                idx.extend(range(joint.idx_v - self.n_base, joint.idx_v - self.n_base + joint.nv))
        return tuple(idx)


def _joint_id(model: pin.Model, name: str) -> int:
    if not model.existJointName(name):
        raise FrameNotFound(name, list(model.names)[1:], "joint")
    return model.getJointId(name)


def nominal_configuration(spec: RobotSpec, model: pin.Model) -> np.ndarray:
    """The configuration of the spec's SRDF state (or neutral), with its joint overrides and base pose."""
    q = pin.neutral(model)
    if spec.srdf is not None:
        pin.loadReferenceConfigurations(model, str(_resource(spec.srdf)), False)
        if spec.srdf_state not in model.referenceConfigurations:
            states = list(model.referenceConfigurations.keys())
            raise InvalidRobotSpec(f"SRDF state {spec.srdf_state!r} not found; choices: {states}")
        q = model.referenceConfigurations[spec.srdf_state].copy()
    for name, value in spec.nominal.items():
        joint = model.joints[_joint_id(model, name)]
        if joint.nq != 1:
            raise InvalidRobotSpec(f"nominal value for multi-DoF joint {name!r} is not supported")
        q[joint.idx_q] = float(value)
    if spec.base_pose is not None:
        q[:7] = spec.base_pose
    if spec.floating_base:
        q[3:7] /= np.linalg.norm(q[3:7])
    return q


def load_robot(name_or_path: str | Path | RobotSpec) -> Robot:
    """Build the :class:`Robot` of a registered name, a TOML spec path, or a spec."""
    spec = resolve_spec(name_or_path)
    urdf = _resource(spec.urdf)
    root = pin.JointModelFreeFlyer() if spec.floating_base else None
    try:
        model = pin.buildModelFromUrdf(str(urdf), root) if root else pin.buildModelFromUrdf(str(urdf))
    except (RuntimeError, ValueError) as exc:
        raise InvalidRobotSpec(f"Pinocchio cannot parse {urdf}: {exc}") from exc
    q_full = nominal_configuration(spec, model)
    if spec.locked_joints:
        lock = [_joint_id(model, name) for name in spec.locked_joints]
        reduced = pin.buildReducedModel(model, lock, q_full)
        q_nominal = pin.neutral(reduced)
        for jid in range(1, reduced.njoints):
            src = model.joints[model.getJointId(reduced.names[jid])]
            dst = reduced.joints[jid]
            q_nominal[dst.idx_q : dst.idx_q + dst.nq] = q_full[src.idx_q : src.idx_q + src.nq]
        model = reduced
    else:
        q_nominal = q_full
    n_base = 6 if spec.floating_base else 0
    tau_max = np.array(model.effortLimit[n_base:], dtype=float)
    robot = Robot(spec, model, urdf, q_nominal, tau_max)
    for name, value in spec.torque_limits.items():
        _joint_id(model, name)
        hit = [i for i, j in enumerate(robot.actuated_joint_names) if j == name]
        tau_max[hit] = float(value)
    if not np.all(np.isfinite(tau_max) & (tau_max > 0)):
        bad = [j for j, t in zip(robot.actuated_joint_names, tau_max) if not 0 < t < np.inf]
        raise InvalidRobotSpec(f"{spec.name}: joints without a positive finite torque limit: {bad}")
    robot.frame_id(spec.ee_frame, "EE frame")
    for name in spec.contact_frames:
        robot.frame_id(name, "contact frame")
    return robot
