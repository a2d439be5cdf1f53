"""The rotation of a unit quaternion ``(x, y, z, w)`` (Pinocchio's order): one formula, NumPy and CasADi.

The ground floor holds it because the features (:mod:`surrogate.features`) need it as well as
the model (friction pyramids, symbolic kinematics) and the transcription's contact constraints.
"""

from __future__ import annotations

import casadi as ca
import numpy as np


def rotation_entries(x, y, z, w) -> list[list]:
    """Rows of the rotation matrix of the unit quaternion ``(x, y, z, w)``; entries of the input's type."""
    return [
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ]


def quat_to_matrix(quat) -> np.ndarray:
    """(3, 3) rotation matrix of a NumPy unit quaternion ``(x, y, z, w)``."""
    return np.array(rotation_entries(*(float(v) for v in quat[:4])))


def quat_to_matrix_sym(quat):
    """Rotation matrix of a CasADi unit quaternion ``(x, y, z, w)`` (a symbolic 3×3)."""
    rows = rotation_entries(quat[0], quat[1], quat[2], quat[3])
    return ca.vertcat(*(ca.horzcat(*row) for row in rows))


def heading(quat) -> np.ndarray:
    """The body x-axis in the world: the first column of :func:`quat_to_matrix`."""
    return quat_to_matrix(quat)[:, 0]


def heading_sym(quat):
    """The body x-axis in the world of a CasADi quaternion: the first column of :func:`quat_to_matrix_sym`."""
    rows = rotation_entries(quat[0], quat[1], quat[2], quat[3])
    return ca.vertcat(*(row[0] for row in rows))
