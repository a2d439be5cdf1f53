"""Kinematics and dynamics wrappers against finite differences and Pinocchio's other algorithms."""

import numpy as np
import pinocchio as pin
import pytest

from trajopt.model.kinematics import frame_positions, inverse_dynamics, stance_jacobians


def random_q(robot, rng):
    q = pin.randomConfiguration(robot.model)
    if robot.spec.floating_base:
        q[:3] = rng.uniform(-1, 1, 3)
    return q


def test_jacobians_match_finite_differences(any_robot):
    rng = np.random.default_rng(0)
    robot, data = any_robot, any_robot.model.createData()
    frames = (*robot.spec.contact_frames, robot.spec.ee_frame)
    for _ in range(3):
        q = random_q(robot, rng)
        jac = stance_jacobians(robot, data, q, robot.spec.contact_frames, robot.spec.ee_frame)
        J = np.vstack([jac.J_s, jac.J_e])
        eps = 1e-6
        fd = np.zeros_like(J)
        for k in range(robot.model.nv):
            dv = np.zeros(robot.model.nv)
            dv[k] = eps
            plus = frame_positions(robot, data, pin.integrate(robot.model, q, dv), frames)
            minus = frame_positions(robot, data, pin.integrate(robot.model, q, -dv), frames)
            fd[:, k] = ((plus - minus) / (2 * eps)).ravel()
        np.testing.assert_allclose(J, fd, atol=1e-7)


def test_gravity_is_gradient_of_potential_energy(any_robot):
    rng = np.random.default_rng(1)
    model, data = any_robot.model, any_robot.model.createData()
    q = random_q(any_robot, rng)
    zero = np.zeros(model.nv)  # at rest, unloaded: the generalised forces are g(q)
    g = inverse_dynamics(any_robot, data, q, zero, zero, np.zeros((0, model.nv)), np.zeros(0))
    eps = 1e-6
    for k in range(model.nv):
        dv = np.zeros(model.nv)
        dv[k] = eps
        up = pin.computePotentialEnergy(model, data, pin.integrate(model, q, dv))
        down = pin.computePotentialEnergy(model, data, pin.integrate(model, q, -dv))
        assert g[k] == pytest.approx((up - down) / (2 * eps), abs=1e-5)


def test_inverse_dynamics_matches_crba_and_nle(any_robot):
    rng = np.random.default_rng(2)
    model, data = any_robot.model, any_robot.model.createData()
    q = random_q(any_robot, rng)
    v, a = rng.normal(size=model.nv), rng.normal(size=model.nv)
    contacts = any_robot.spec.contact_frames
    J_s = stance_jacobians(any_robot, data, q, contacts, any_robot.spec.ee_frame).J_s
    lam = rng.normal(size=3 * len(contacts))
    M = pin.crba(model, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    expected = M @ a + pin.nonLinearEffects(model, data, q, v) - J_s.T @ lam
    np.testing.assert_allclose(inverse_dynamics(any_robot, data, q, v, a, J_s, lam), expected, atol=1e-9)


def test_model_gravity_is_the_spec_constant(any_robot):
    np.testing.assert_array_equal(any_robot.model.gravity.linear, [0, 0, -9.81])
