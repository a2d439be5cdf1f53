"""Registered robots and their models loaded from example-robot-data (DESIGN §1).

A :class:`~trajopt.model.robot_spec.RobotSpec` is plain data (registered here, or read from a
user's TOML file); :func:`load_robot` turns it into a :class:`Robot`: the Pinocchio model plus the
resolved nominal configuration, torque limits and frame ids. Pinocchio ``Data`` is never stored:
callers create it with ``robot.model.createData()``.
"""

from __future__ import annotations

import importlib.metadata
from collections.abc import Mapping
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from types import MappingProxyType

import numpy as np
import pinocchio as pin

from surrogate.errors import FrameNotFound, InvalidRobotSpec, UnknownRobot
from surrogate.manifest import sha256_file, sha256_json
from trajopt.model.robot_spec import TORQUE_LIMIT_MAX, RobotSpec, spec_from_toml


def robots_dir() -> Path:
    """Folder of the robot descriptions inside the installed example-robot-data package."""
    dist = importlib.metadata.distribution("example-robot-data")
    return Path(str(dist.locate_file("cmeel.prefix/share/example-robot-data/robots")))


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
        return sha256_file(self.urdf_path)

    @cached_property
    def identity(self) -> str:
        """SHA-256 of everything that defines this robot: the full spec and the URDF's content.

        Two robots with one name but other limits, locked joints, contacts or EE differ here.
        """
        payload = {"spec": self.spec.as_dict(), "urdf_sha256": self.urdf_sha256}
        return sha256_json(payload)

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
