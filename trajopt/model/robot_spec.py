"""A robot's spec: plain data, checked on construction, read from a mapping or a TOML file (DESIGN §1).

:class:`RobotSpec` holds no code, so that a user's TOML file can describe a robot;
:func:`spec_from_mapping` type-checks every field (no coercion) before the spec checks its values.
:mod:`trajopt.model.robots` registers specs and loads them into Pinocchio models.
"""

from __future__ import annotations

import dataclasses
import json
import re
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

from surrogate.errors import InvalidRobotSpec
from trajopt.model.friction import MU_MAX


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
