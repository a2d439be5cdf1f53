"""Friction pyramids (SPEC §2)."""

from __future__ import annotations

import numpy as np

FACE_NAMES = ("+t", "-t", "+b", "-b", "unilateral")


def tangent_basis(normal: np.ndarray) -> np.ndarray:
    """Rows ``(t, b, n)``, right-handed; ``t`` is world x projected on the contact plane.

    If the normal is (nearly) along x, world y is projected instead.
    """
    n = np.asarray(normal, dtype=float)
    n = n / np.linalg.norm(n)
    ref = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    t = ref - (ref @ n) * n
    t /= np.linalg.norm(t)
    b = np.array([n[1] * t[2] - n[2] * t[1], n[2] * t[0] - n[0] * t[2], n[0] * t[1] - n[1] * t[0]])
    return np.array([t, b, n])


def pyramid_rows(normal: np.ndarray, mu: float) -> np.ndarray:
    """Rows ``A`` (5, 3) with ``A f <= 0`` iff ``f`` is in the pyramid (SPEC §2)."""
    t, b, n = tangent_basis(normal)
    c = mu / np.sqrt(2.0)
    return np.array([t - c * n, -t - c * n, b - c * n, -b - c * n, -n])


def slope_normal(slope_rad: float, heading_rad: float = 0.0) -> np.ndarray:
    """Unit normal of a plane tilted by ``slope_rad``, rising along the world heading angle."""
    s, c = np.sin(slope_rad), np.cos(slope_rad)
    return np.array([-s * np.cos(heading_rad), -s * np.sin(heading_rad), c])
