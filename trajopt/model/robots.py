"""Robot specs and models loaded from example-robot-data (DESIGN §1).

A :class:`RobotSpec` is plain data (registered here, or read from a user's TOML file);
:func:`load_robot` turns it into a :class:`Robot`: the Pinocchio model plus the resolved
nominal configuration, torque limits and frame ids. Pinocchio ``Data`` is never stored:
callers create it with ``robot.model.createData()``.
"""

from __future__ import annotations

import dataclasses
import hashlib
import importlib.metadata
import json
import re
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from types import MappingProxyType

import numpy as np
import pinocchio as pin

from surrogate.errors import FrameNotFound, InvalidRobotSpec, UnknownRobot
from trajopt.model.friction import MU_MAX


def robots_dir() -> Path:
    """Folder of the robot descriptions inside the installed example-robot-data package."""
    dist = importlib.metadata.distribution("example-robot-data")
    return Path(str(dist.locate_file("cmeel.prefix/share/example-robot-data/robots")))


def _is_number(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool)


def _is_finite(x) -> bool:
    return _is_number(x) and bool(np.isfinite(x))


@dataclass(frozen=True)
class Payload:
    """A rigid payload held at the EE frame: a point mass, or a solid cylinder along the frame's z axis."""

    mass: float
    """[kg], > 0."""
    radius: float = 0.0
    """Cylinder radius [m]; 0 with ``length`` 0: a point mass."""
    length: float = 0.0
    """Cylinder length [m] along the EE frame's z axis."""
    offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Centre of mass in the EE frame [m]."""

    def __post_init__(self) -> None:
        if not (_is_finite(self.mass) and self.mass > 0):
            raise InvalidRobotSpec(f"payload mass must be a number > 0 kg (finite), got {self.mass!r}")
        if not all(_is_finite(x) and x >= 0 for x in (self.radius, self.length)):
            raise InvalidRobotSpec(f"payload radius and length must be finite numbers >= 0 m, got "
                                   f"{self.radius!r}, {self.length!r}")  # fmt: skip
        if len(self.offset) != 3 or not all(_is_finite(x) for x in self.offset):
            raise InvalidRobotSpec(f"payload offset must be 3 finite numbers [m], got {self.offset!r}")
        with np.errstate(over="ignore"):
            finite = np.all(np.isfinite(self._rotational())) and np.isfinite(self.mass * np.sum(self.offset))
        if not finite:
            raise InvalidRobotSpec(f"payload of {self.mass:g} kg with these dimensions has no finite inertia")

    def _rotational(self) -> np.ndarray:
        """Rotational inertia about the centre of mass [kg m²] (the cylinder's axis along z)."""
        m, r, h = self.mass, self.radius, self.length
        return np.diag([m * (3 * r * r + h * h) / 12, m * (3 * r * r + h * h) / 12, m * r * r / 2])

    def inertia(self) -> pin.Inertia:
        """Spatial inertia about the EE frame's origin (the cylinder's axis along z)."""
        return pin.Inertia(self.mass, np.array(self.offset, float), self._rotational())


TORQUE_LIMIT_MAX = 1e6
"""[N·m] Largest torque limit: 100× an excavator's boom joint. Far larger limits leave the SUF program
badly scaled (a limit of 1e10 N·m beside 100 N·m ones made Clarabel report a bounded SUF unbounded)."""
NAME_PATTERN = re.compile(r"[A-Za-z0-9_\-][A-Za-z0-9_.\-]{0,63}")
"""A robot's name names folders (``out/learn/NAME``): no path separators, no leading dot."""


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
    payload: Payload | None = None
    """A payload at the EE frame, part of the model: dynamics, SUF and every objective see it."""

    def __post_init__(self) -> None:
        if not (_is_finite(self.friction) and 0 < self.friction <= MU_MAX):
            raise InvalidRobotSpec(f"{self.name}: friction must be a number in (0, {MU_MAX:g}], got "
                                   f"{self.friction!r}")  # fmt: skip
        if self.floating_base and not self.contact_frames:
            raise InvalidRobotSpec(f"{self.name}: a floating-base robot needs contact_frames")
        self._check_base_pose()
        for key in ("contact_frames", "locked_joints"):
            names = getattr(self, key)
            if len(set(names)) != len(names):
                raise InvalidRobotSpec(f"{self.name}: {key} names a frame or joint twice: {list(names)}")
        bad = {k: v for k, v in self.nominal.items() if not _is_finite(v)}
        if bad:
            raise InvalidRobotSpec(f"{self.name}: nominal joint values must be finite numbers, got {bad}")
        if not (isinstance(self.name, str) and NAME_PATTERN.fullmatch(self.name)):
            raise InvalidRobotSpec(f"robot name {self.name!r} must be 1 to 64 letters, digits, '_', '-' or "
                                   "'.', not starting with '.' (it names folders)")  # fmt: skip
        limits = self.torque_limits.items()
        bad = {k: v for k, v in limits if not (_is_finite(v) and 0 < v <= TORQUE_LIMIT_MAX)}
        if bad:
            raise InvalidRobotSpec(f"{self.name}: torque_limits must be numbers in (0, {TORQUE_LIMIT_MAX:g}] "
                                   f"[N·m], got {bad}")  # fmt: skip
        if (self.srdf is None) != (self.srdf_state is None):
            raise InvalidRobotSpec(f"{self.name}: give both srdf and srdf_state, or neither")

    def _check_base_pose(self) -> None:
        """``base_pose``: a floating base only, 7 finite numbers with a non-zero quaternion."""
        pose = self.base_pose
        if pose is None:
            return
        if not self.floating_base:
            raise InvalidRobotSpec(f"{self.name}: base_pose is for a floating base only; this spec has "
                                   "floating_base = false (set the joints with nominal)")  # fmt: skip
        if len(pose) != 7 or not all(_is_finite(v) for v in pose):
            raise InvalidRobotSpec(f"{self.name}: base_pose needs 7 finite numbers (xyz + quat xyzw), got "
                                   f"{pose!r}")  # fmt: skip
        if not np.linalg.norm(np.asarray(pose[3:], float)) > 1e-9:
            raise InvalidRobotSpec(f"{self.name}: base_pose quaternion (the last 4 numbers) must be non-zero")

    def as_dict(self) -> dict:
        """JSON-ready form (tuples as lists), stored in datasets, checkpoints and trajectory files.

        ``payload`` appears only when set, so specs stored before it existed still match.
        """
        out = json.loads(json.dumps(dataclasses.asdict(self), default=str))
        if out["payload"] is None:
            del out["payload"]
        return out

    @classmethod
    def from_dict(cls, raw: dict) -> RobotSpec:
        """The spec of :meth:`as_dict` (for example read back from a trajectory file)."""
        return spec_from_mapping(raw, "stored robot spec")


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


def _names(where: str, key: str, value) -> tuple[str, ...]:
    if not isinstance(value, (list, tuple)) or not all(isinstance(v, str) for v in value):
        raise InvalidRobotSpec(f"{where}: {key} must be a list of frame or joint names, got {value!r}")
    return tuple(value)


def _number_table(where: str, key: str, value) -> dict[str, float]:
    if not isinstance(value, dict) or not all(isinstance(k, str) and _is_number(v) for k, v in value.items()):
        raise InvalidRobotSpec(f"{where}: {key} must be a table of joint name = number, got {value!r}")
    return {k: float(v) for k, v in value.items()}


def spec_from_mapping(raw: dict, where: str) -> RobotSpec:
    """A :class:`RobotSpec` from a mapping of its fields, every field type-checked (no coercion)."""
    if not isinstance(raw, dict):
        raise InvalidRobotSpec(f"{where}: a robot spec is a table of fields, got {type(raw).__name__}")
    allowed = set(RobotSpec.__dataclass_fields__)
    unknown = set(raw) - allowed
    if unknown:
        raise InvalidRobotSpec(f"{where}: unknown keys {sorted(unknown)}; allowed keys: {sorted(allowed)}")
    out = dict(raw)
    if not isinstance(out.get("floating_base"), bool):
        raise InvalidRobotSpec(f"{where}: floating_base must be true or false")
    for key in ("name", "urdf", "ee_frame"):
        if not isinstance(out.get(key), str):
            raise InvalidRobotSpec(f"{where}: {key} (a string) is required")
    for key in ("srdf", "srdf_state"):
        if out.get(key) is not None and not isinstance(out[key], str):
            raise InvalidRobotSpec(f"{where}: {key} must be a string")
    for key in ("contact_frames", "locked_joints"):
        if key in out:
            out[key] = _names(where, key, out[key])
    for key in ("nominal", "torque_limits"):
        if key in out:
            out[key] = _number_table(where, key, out[key])
    if out.get("base_pose") is not None:
        pose = out["base_pose"]
        if not isinstance(pose, (list, tuple)) or not all(_is_number(v) for v in pose):
            raise InvalidRobotSpec(f"{where}: base_pose must be 7 numbers (xyz + quat xyzw), got {pose!r}")
        out["base_pose"] = tuple(float(v) for v in pose)
    if out.get("payload") is not None:
        raw_payload = out["payload"]
        fields = set(Payload.__dataclass_fields__)
        if not isinstance(raw_payload, dict) or not set(raw_payload) <= fields or "mass" not in raw_payload:
            raise InvalidRobotSpec(f"{where}: payload must be a table with mass and optionally radius, "
                                   f"length, offset; got {raw_payload!r}")  # fmt: skip
        values = dict(raw_payload)
        if "offset" in values:
            if not isinstance(values["offset"], (list, tuple)):
                raise InvalidRobotSpec(f"{where}: payload offset must be 3 numbers, got {values['offset']!r}")
            values["offset"] = tuple(values["offset"])
        try:
            out["payload"] = Payload(**values)
        except InvalidRobotSpec as exc:
            raise InvalidRobotSpec(f"{where}: {exc}") from None
    if "friction" in out:
        if not _is_number(out["friction"]):
            raise InvalidRobotSpec(f"{where}: friction must be a number, got {out['friction']!r}")
        out["friction"] = float(out["friction"])
    return RobotSpec(**out)


def spec_from_toml(path: str | Path) -> RobotSpec:
    """Read a :class:`RobotSpec` from a TOML file (see ``docs/robot_spec_example.toml``)."""
    path = Path(path)
    try:
        raw = tomllib.loads(path.read_text())
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise InvalidRobotSpec(f"cannot read robot spec {path}: {exc}") from exc
    raw.setdefault("name", path.stem)
    return spec_from_mapping(raw, str(path))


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
    def identity(self) -> str:
        """SHA-256 of everything that defines this robot: the full spec and the URDF's content.

        Two robots with one name but other limits, locked joints, contacts or EE differ here.
        """
        payload = {"spec": self.spec.as_dict(), "urdf_sha256": self.urdf_sha256}
        return hashlib.sha256(json.dumps(payload, sort_keys=True).encode()).hexdigest()

    @cached_property
    def total_mass(self) -> float:
        """Sum of the link masses [kg]."""
        return float(sum(inertia.mass for inertia in self.model.inertias))

    def frame_id(self, name: str, role: str = "frame") -> int:
        """Pinocchio id of a frame (a body frame where a joint frame has the same name).

        Raises :class:`FrameNotFound` listing the valid names. Found ids are kept per robot
        (the search is a scan of every frame).
        """
        found = self._frame_ids
        if name not in found:
            found[name] = frame_index(self.model, name, role)
        return found[name]

    @cached_property
    def _frame_ids(self) -> dict[str, int]:
        return {}

    def check_contacts(self, contacts: tuple[str, ...]) -> tuple[str, ...]:
        """Validate a contact subset: each must be one of the spec's contact frames."""
        for name in contacts:
            if name not in self.spec.contact_frames and not self.spec.contact_frames:
                raise InvalidRobotSpec(
                    f"contact frame {name!r}: {self.name} declares no contact frames; list them as "
                    "contact_frames in a robot spec .toml (a fixed-base robot may have some too)"
                )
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


def frame_index(model: pin.Model, name: str, role: str = "frame") -> int:
    """Id of the frame ``name``; of several frames with that name, the body frame.

    URDFs may give a joint and a link one name (example-robot-data's B1 + Z1 does):
    a force acts on a body, so the body frame is meant. :class:`FrameNotFound` lists the
    valid names; :class:`InvalidRobotSpec` names the types when the choice is not clear.
    """
    matches = [i for i, f in enumerate(model.frames) if f.name == name]
    if not matches:
        raise FrameNotFound(name, {f.name for f in model.frames}, role)
    if len(matches) == 1:
        return matches[0]
    bodies = [i for i in matches if model.frames[i].type == pin.FrameType.BODY]
    if len(bodies) == 1:
        return bodies[0]
    kinds = ", ".join(str(model.frames[i].type).split(".")[-1] for i in matches)
    raise InvalidRobotSpec(
        f"{role} {name!r} names {len(matches)} frames ({kinds}) and none is a single body frame"
    )


def _joint_id(model: pin.Model, name: str) -> int:
    if not model.existJointName(name):
        raise FrameNotFound(name, list(model.names)[1:], "joint")
    return model.getJointId(name)


def _lockable_joint(spec: RobotSpec, model: pin.Model, name: str) -> int:
    """Id of a joint in ``locked_joints``; the floating base's own joint cannot be locked."""
    jid = _joint_id(model, name)
    if jid == 0:
        raise InvalidRobotSpec(f"{spec.name}: locked_joints names {name!r}, which is the world, not a joint")
    if spec.floating_base and model.joints[jid].idx_v < 6:
        raise InvalidRobotSpec(f"{spec.name}: locked_joints names {name!r}, the floating base's joint; a "
                               "floating base cannot be locked (set floating_base = false for a fixed base)")
    return jid


def nominal_configuration(spec: RobotSpec, model: pin.Model) -> np.ndarray:
    """The configuration of the spec's SRDF state (or neutral), with its joint overrides and base pose."""
    q = pin.neutral(model)
    if spec.srdf is not None:
        pin.loadReferenceConfigurations(model, str(_resource(spec.srdf)), False)
        if spec.srdf_state not in model.referenceConfigurations:
            states = sorted(entry.key() for entry in model.referenceConfigurations)
            raise InvalidRobotSpec(f"SRDF state {spec.srdf_state!r} not found; choices: {states}")
        q = model.referenceConfigurations[spec.srdf_state].copy()
    for name, value in spec.nominal.items():
        joint = model.joints[_joint_id(model, name)]
        if joint.nq != 1:
            raise InvalidRobotSpec(f"nominal value for multi-DoF joint {name!r} is not supported")
        low, high = model.lowerPositionLimit[joint.idx_q], model.upperPositionLimit[joint.idx_q]
        if not low - 1e-9 <= value <= high + 1e-9:
            raise InvalidRobotSpec(f"{spec.name}: nominal {name} = {value:g} is outside its position limits "
                                   f"[{low:g}, {high:g}]")  # fmt: skip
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
        lock = [_lockable_joint(spec, model, name) for name in spec.locked_joints]
        reduced = pin.buildReducedModel(model, lock, q_full)
        q_nominal = pin.neutral(reduced)
        for jid in range(1, reduced.njoints):
            src = model.joints[model.getJointId(reduced.names[jid])]
            dst = reduced.joints[jid]
            q_nominal[dst.idx_q : dst.idx_q + dst.nq] = q_full[src.idx_q : src.idx_q + src.nq]
        model = reduced
        if model.nv <= (6 if spec.floating_base else 0):
            raise InvalidRobotSpec(f"{spec.name}: locked_joints leave no actuated joint")
    else:
        q_nominal = q_full
    if spec.payload is not None:
        frame = model.frames[frame_index(model, spec.ee_frame, "EE frame")]
        model.appendBodyToJoint(frame.parentJoint, spec.payload.inertia(), frame.placement)
    n_base = 6 if spec.floating_base else 0
    tau_max = np.array(model.effortLimit[n_base:], dtype=float)
    robot = Robot(spec, model, urdf, q_nominal, tau_max)
    for name, value in spec.torque_limits.items():
        _joint_id(model, name)
        hit = [i for i, j in enumerate(robot.actuated_joint_names) if j == name]
        if not hit:
            raise InvalidRobotSpec(f"{spec.name}: torque_limits names {name!r}, not an actuated joint")
        tau_max[hit] = float(value)
    if not np.all(np.isfinite(tau_max) & (tau_max > 0) & (tau_max <= TORQUE_LIMIT_MAX)):
        bad = [j for j, t in zip(robot.actuated_joint_names, tau_max) if not 0 < t <= TORQUE_LIMIT_MAX]
        raise InvalidRobotSpec(f"{spec.name}: joints without a torque limit in (0, {TORQUE_LIMIT_MAX:g}] N·m "
                               f"(set torque_limits in the spec): {bad}")  # fmt: skip
    robot.frame_id(spec.ee_frame, "EE frame")
    for name in spec.contact_frames:
        robot.frame_id(name, "contact frame")
    return robot
