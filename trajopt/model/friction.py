"""Friction pyramids (DESIGN §2).

DESIGN §2 leaves the orientation of the tangents ``t, b`` open. Here ``t`` is a reference
direction projected on the contact plane; :func:`base_heading` gives the reference used
everywhere in the package: the floating base's x-axis. The pyramid thus turns with the
robot, and the SUF on flat ground does not change with a base yaw (nor a translation).
"""

from __future__ import annotations

import numpy as np

from surrogate.quaternion import heading

FACE_NAMES = ("+t", "-t", "+b", "-b", "unilateral")
MU_MAX = 1e4
"""Largest friction coefficient accepted: far past any surface (rubber on concrete is about 1), where the
pyramid is already a half-space to 1e-4; beyond it the SUF's programs lose their scale."""
WORLD_X = np.array([1.0, 0.0, 0.0])


def tangent_basis(normal: np.ndarray, reference: np.ndarray = WORLD_X) -> np.ndarray:
    """Rows ``(t, b, n)``, right-handed; ``t`` is ``reference`` projected on the contact plane.

    If ``reference`` is (nearly) along the normal, the next world axis is projected instead.
    """
    n = np.asarray(normal, dtype=float)
    n = n / np.linalg.norm(n)
    ref = np.asarray(reference, dtype=float)
    t = ref - (ref @ n) * n
    if np.linalg.norm(t) < 0.1 * np.linalg.norm(ref):
        ref = np.array([ref[2], ref[0], ref[1]])  # a different, non-parallel axis
        t = ref - (ref @ n) * n
    t /= np.linalg.norm(t)
    b = np.array([n[1] * t[2] - n[2] * t[1], n[2] * t[0] - n[0] * t[2], n[0] * t[1] - n[1] * t[0]])
    return np.array([t, b, n])


def pyramid_rows(normal: np.ndarray, mu: float, reference: np.ndarray = WORLD_X) -> np.ndarray:
    """Rows ``A`` (5, 3) with ``A f <= 0`` iff ``f`` is in the pyramid (DESIGN §2)."""
    t, b, n = tangent_basis(normal, reference)
    c = mu / np.sqrt(2.0)
    return np.array([t - c * n, -t - c * n, b - c * n, -b - c * n, -n])


def base_heading(q: np.ndarray, floating_base: bool) -> np.ndarray:
    """World x-axis of the floating base (pyramid reference); world x for a fixed base."""
    if not floating_base:
        return WORLD_X
    return heading(q[3:7])


def contact_pyramids(q: np.ndarray, floating_base: bool, normals: np.ndarray, mu: float) -> np.ndarray:
    """(n_c, 5, 3) pyramid rows of every contact of a state; vectorised :func:`pyramid_rows`."""
    n = np.asarray(normals, dtype=float).reshape(-1, 3)
    n = n / np.sqrt((n * n).sum(axis=1))[:, None]
    ref = base_heading(q, floating_base)
    t = ref - (n @ ref)[:, None] * n
    length = np.sqrt((t * t).sum(axis=1))
    short = length < 0.1 * np.sqrt(ref @ ref)
    if short.any():  # same fallback as tangent_basis
        alt = np.array([ref[2], ref[0], ref[1]])
        t[short] = alt - (n[short] @ alt)[:, None] * n[short]
        length = np.sqrt((t * t).sum(axis=1))
    t /= length[:, None]
    b = n[:, [1, 2, 0]] * t[:, [2, 0, 1]] - n[:, [2, 0, 1]] * t[:, [1, 2, 0]]  # n × t
    cn = (mu / np.sqrt(2.0)) * n
    return np.stack([t - cn, -t - cn, b - cn, -b - cn, -n], axis=1)


def slope_normal(slope_rad: float, heading_rad: float = 0.0) -> np.ndarray:
    """Unit normal of a plane tilted by ``slope_rad``, rising along the world heading angle."""
    s, c = np.sin(slope_rad), np.cos(slope_rad)
    return np.array([-s * np.cos(heading_rad), -s * np.sin(heading_rad), c])
