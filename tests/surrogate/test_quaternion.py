"""The one quaternion → rotation formula, against Pinocchio, in NumPy and CasADi."""

import casadi as ca
import numpy as np
import pinocchio as pin

from surrogate.quaternion import heading, heading_sym, quat_to_matrix, quat_to_matrix_sym


def test_numpy_and_casadi_rotations_match_pinocchio():
    rng = np.random.default_rng(0)
    for _ in range(5):
        quat = rng.normal(size=4)
        quat /= np.linalg.norm(quat)
        expected = pin.Quaternion(quat[3], *quat[:3]).toRotationMatrix()  # pin takes (w, x, y, z)
        np.testing.assert_allclose(quat_to_matrix(quat), expected, atol=1e-12)
        np.testing.assert_allclose(np.array(ca.DM(quat_to_matrix_sym(ca.DM(quat)))), expected, atol=1e-12)
        np.testing.assert_allclose(heading(quat), expected[:, 0], atol=1e-12)
        symbolic = np.array(ca.DM(heading_sym(ca.DM(quat)))).ravel()
        np.testing.assert_allclose(symbolic, expected[:, 0], atol=1e-12)


def test_symbolic_rotation_is_the_numeric_one_bit_for_bit():
    q = ca.SX.sym("q", 4)
    f = ca.Function("R", [q], [quat_to_matrix_sym(q)])
    quat = np.array([0.1, -0.7, 0.3, 0.5])
    quat /= np.linalg.norm(quat)
    assert np.array_equal(np.array(f(quat)), quat_to_matrix(quat))
