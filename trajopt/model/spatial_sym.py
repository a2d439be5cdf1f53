"""Spatial algebra in CasADi expressions: skew matrices, quaternions, exponentials, 6-D motions and forces.

Pinocchio's conventions (``docs/DESIGN.md`` §1): motions and forces are ``(linear, angular)``;
quaternions are ``(x, y, z, w)``, their rotation is :mod:`surrogate.quaternion`. Used by
:mod:`trajopt.model.symbolic`; tested through it against Pinocchio.
"""

from __future__ import annotations

import casadi as ca
import numpy as np


def skew(w):
    """The matrix ``[w]×`` of a CasADi 3-vector (``[w]× x = w × x``)."""
    return ca.vertcat(
        ca.horzcat(0, -w[2], w[1]),
        ca.horzcat(w[2], 0, -w[0]),
        ca.horzcat(-w[1], w[0], 0),
    )


def axis_rotation(axis: np.ndarray, angle):
    """Rodrigues' formula for a fixed unit axis."""
    K = ca.DM(skew_np(axis))
    return ca.DM.eye(3) + ca.sin(angle) * K + (1 - ca.cos(angle)) * (K @ K)


def skew_np(w: np.ndarray) -> np.ndarray:
    """The matrix ``[w]×`` of a NumPy 3-vector."""
    return np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])


def inv_act_motion(R, p, v, w):
    """``M⁻¹ · (v, w)`` for ``M = (R, p)``."""
    return R.T @ (v - ca.cross(p, w)), R.T @ w


def act_force(R, p, f, n):
    """``M · (f, n)`` for ``M = (R, p)``."""
    Rf = R @ f
    return Rf, ca.cross(p, Rf) + R @ n


def motion_cross(m1, m2):
    """``m1 × m2`` for 6-D motions ``(linear, angular)``."""
    v1, w1, v2, w2 = m1[:3], m1[3:], m2[:3], m2[3:]
    return ca.vertcat(ca.cross(w1, v2) + ca.cross(v1, w2), ca.cross(w1, w2))


def force_cross(m, f):
    """``m ×* f`` for a 6-D motion and force ``(linear, angular)``."""
    v, w, lin, ang = m[:3], m[3:], f[:3], f[3:]
    return ca.vertcat(ca.cross(w, lin), ca.cross(w, ang) + ca.cross(v, lin))


def exp6_translation(v, w):
    """Translation part ``V(ω) v`` of the SE(3) exponential of the twist ``(v, ω)``."""
    t2 = ca.dot(w, w)
    t = ca.sqrt(t2 + 1e-300)
    small = t2 < 1e-8
    b = ca.if_else(small, 0.5 - t2 / 24, (1 - ca.cos(t)) / t2)
    c = ca.if_else(small, 1.0 / 6 - t2 / 120, (t - ca.sin(t)) / (t2 * t))
    K = skew(w)
    return v + b * (K @ v) + c * (K @ (K @ v))


def quat_multiply(a, b):
    """Hamilton product of quaternions ``(x, y, z, w)``."""
    av, aw, bv, bw = a[:3], a[3], b[:3], b[3]
    return ca.vertcat(aw * bv + bw * av + ca.cross(av, bv), aw * bw - ca.dot(av, bv))


def quat_exp(phi):
    """Unit quaternion of the rotation vector ``φ``; Taylor-safe near 0."""
    t2 = ca.dot(phi, phi)
    t = ca.sqrt(t2 + 1e-300)
    small = t2 < 1e-8
    s = ca.if_else(small, 0.5 - t2 / 48, ca.sin(t / 2) / t)
    c = ca.if_else(small, 1 - t2 / 8, ca.cos(t / 2))
    return ca.vertcat(s * phi, c)
