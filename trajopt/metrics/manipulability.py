"""Chiacchio's torque-scaled manipulability ``w′ = √det(J′J′ᵀ)``, ``J′ = J_e,j W``, ``W = diag(1/τ_max)``."""

from __future__ import annotations

import casadi as ca
import numpy as np

from trajopt.model.kinematics import stance_jacobians
from trajopt.model.robots import Robot

SPD_FLOOR = 1e-12
"""Added to the diagonal of ``J′J′ᵀ`` (in units of its nominal trace) so that the Cholesky factor exists."""


def scaled_jacobian(robot: Robot, q: np.ndarray) -> np.ndarray:
    """(3, n_j) ``J′ = J_e,j W``: the EE's linear Jacobian on the actuated joints, columns over ``τ_max``."""
    J_e = stance_jacobians(robot, robot.model.createData(), np.asarray(q, float), (), robot.spec.ee_frame).J_e
    return J_e[:, robot.n_base :] / robot.tau_max


def scaled_manipulability(robot: Robot, q: np.ndarray) -> float:
    """``w′(q)`` from the determinant (numpy)."""
    J = scaled_jacobian(robot, q)
    return float(np.sqrt(max(np.linalg.det(J @ J.T), 0.0)))


def cholesky_root_det3(A) -> ca.SX:
    """``√det A`` of a symmetric positive definite 3 × 3 CasADi matrix: its Cholesky diagonal's product.

    Smooth wherever ``A`` is positive definite, unlike ``√`` of the determinant near 0.
    """
    l11 = ca.sqrt(A[0, 0])
    l21, l31 = A[1, 0] / l11, A[2, 0] / l11
    l22 = ca.sqrt(A[1, 1] - l21**2)
    l32 = (A[2, 1] - l31 * l21) / l22
    l33 = ca.sqrt(A[2, 2] - l31**2 - l32**2)
    return l11 * l22 * l33
