"""Input features of the SUF surrogate, twice: NumPy (datasets) and CasADi (trajectory optimisation).

``base-frame-v1`` (DESIGN §1 conventions): joint positions, joint torques, gravity's direction
in the base frame, then per contact its stance flag, its force and its normal in the base
frame, and μ. No position and no yaw enters, so the features (and the SUF, with pyramids
that follow the base heading) do not change with a world translation or a base yaw on
flat ground. For a fixed base the base frame is the world frame.

``configuration-v1`` (the best-force SUF ρ_best, DESIGN §3.5): the same without torques and
forces, which ρ_best chooses itself: joint positions, gravity in the base frame, per contact
its stance flag and normal, and μ. ``τ`` and ``λ`` are accepted and ignored.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from surrogate.quaternion import quat_to_matrix, quat_to_matrix_sym

FEATURE_VERSION = "base-frame-v1"
CONFIGURATION_VERSION = "configuration-v1"
FEATURE_VERSIONS = (FEATURE_VERSION, CONFIGURATION_VERSION)
TARGET_FEATURE_VERSIONS = {"affine": FEATURE_VERSION, "true": FEATURE_VERSION, "cone": FEATURE_VERSION,
                           "best": CONFIGURATION_VERSION}  # fmt: skip
"""Surrogate target → the features it is learned on: ρ_best (``best``) from the configuration alone.

The data of the targets' measures (:mod:`trajopt.measures`), kept here so the ground floor needs no
import upward."""


@dataclass(frozen=True)
class FeatureSpec:
    """Which robot the features describe; saved in every checkpoint and compared on load."""

    n_joints: int
    n_contacts: int
    floating_base: bool
    version: str = FEATURE_VERSION

    def __post_init__(self) -> None:
        if self.version not in FEATURE_VERSIONS:
            raise ValueError(f"feature version must be one of {FEATURE_VERSIONS}, got {self.version!r}")

    @property
    def uses_forces(self) -> bool:
        """True when torques and contact forces are features (``base-frame-v1``)."""
        return self.version == FEATURE_VERSION

    @property
    def dim(self) -> int:
        """Number of features."""
        if self.uses_forces:
            return 2 * self.n_joints + 3 + 7 * self.n_contacts + 1
        return self.n_joints + 3 + 4 * self.n_contacts + 1

    def force_indices(self) -> tuple[int, ...]:
        """Positions of the torque and contact-force features (the affine SUF is concave in them)."""
        return tuple(i for i, n in enumerate(self.names()) if n.startswith(("tau", "lam")))

    def names(self) -> list[str]:
        """One name per feature, in order."""
        out = [f"q{i}" for i in range(self.n_joints)]
        out += [f"tau{i}" for i in range(self.n_joints)] if self.uses_forces else []
        out += ["g_x", "g_y", "g_z"]
        for c in range(self.n_contacts):
            out += [f"stance{c}"] + ([f"lam{c}_x", f"lam{c}_y", f"lam{c}_z"] if self.uses_forces else [])
            out += [f"n{c}_x", f"n{c}_y", f"n{c}_z"]
        return out + ["mu"]


def features_numpy(spec: FeatureSpec, q, tau, lam, stance, normals, mu) -> np.ndarray:
    """Features of one state.

    ``lam`` (3 n_c) and ``normals`` (n_c, 3) cover every contact frame of the robot, with
    zero force where ``stance`` is 0.
    """
    q, tau, lam = np.asarray(q, float), np.asarray(tau, float), np.asarray(lam, float)
    R = quat_to_matrix(q[3:7]) if spec.floating_base else np.eye(3)
    joints = q[7:] if spec.floating_base else q
    forces = spec.uses_forces
    parts = [joints, *([tau] if forces else []), R.T @ np.array([0.0, 0.0, -1.0])]
    normals = np.asarray(normals, float).reshape(spec.n_contacts, 3)
    for c in range(spec.n_contacts):
        parts += [[float(stance[c])], *([R.T @ lam[3 * c : 3 * c + 3]] if forces else []), R.T @ normals[c]]
    parts.append([float(mu)])
    out = np.concatenate(parts)
    assert out.size == spec.dim
    return out


def features_casadi(spec: FeatureSpec, q, tau, lam, stance, normals, mu):
    """The features of :func:`features_numpy` as a CasADi expression.

    Every argument may be symbolic or numeric; ``normals`` is ``(n_c, 3)`` or flat ``3 n_c``.
    """
    R = quat_to_matrix_sym(q[3:7]) if spec.floating_base else ca.DM.eye(3)
    joints = q[7:] if spec.floating_base else q
    forces = spec.uses_forces
    parts = [joints, *([tau] if forces else []), R.T @ ca.DM([0.0, 0.0, -1.0])]
    if not isinstance(normals, (ca.SX, ca.MX)):
        normals = ca.DM(np.asarray(normals, float).reshape(-1))
    if not isinstance(stance, (ca.SX, ca.MX)):
        stance = ca.DM(np.asarray(stance, float).reshape(-1))
    for c in range(spec.n_contacts):
        parts += [
            stance[c],
            *([R.T @ lam[3 * c : 3 * c + 3]] if forces else []),
            R.T @ normals[3 * c : 3 * c + 3],
        ]
    parts.append(mu)
    return ca.vertcat(*parts)
