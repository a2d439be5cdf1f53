"""CasADi dynamics and kinematics against Pinocchio at random states (1e-9)."""

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest

from trajopt.model.symbolic import SymbolicRobot


@pytest.fixture(scope="module")
def symbolic(any_robot):
    return SymbolicRobot(any_robot)


def random_state(robot, rng):
    q = pin.randomConfiguration(robot.model)
    if robot.spec.floating_base:
        q[:3] = rng.uniform(-1, 1, 3)
    return q, rng.normal(size=robot.model.nv), rng.normal(size=robot.model.nv)


def test_rnea_matches_pinocchio(any_robot, symbolic):
    rnea = symbolic.function("rnea")
    rng = np.random.default_rng(0)
    data = any_robot.model.createData()
    for _ in range(5):
        q, v, a = random_state(any_robot, rng)
        expected = pin.rnea(any_robot.model, data, q, v, a)
        np.testing.assert_allclose(np.array(rnea(q, v, a)).ravel(), expected, atol=1e-9, rtol=0)


def test_frame_positions_and_jacobians_match_pinocchio(any_robot, symbolic):
    rng = np.random.default_rng(1)
    model, data = any_robot.model, any_robot.model.createData()
    frames = (*any_robot.spec.contact_frames, any_robot.spec.ee_frame)
    funcs = {f: (symbolic.function("position", f), symbolic.function("jacobian", f)) for f in frames}
    for _ in range(5):
        q, _, _ = random_state(any_robot, rng)
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        for f, (pos, jac) in funcs.items():
            fid = model.getFrameId(f)
            np.testing.assert_allclose(np.array(pos(q)).ravel(), data.oMf[fid].translation, atol=1e-9, rtol=0)
            J = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)[:3]
            np.testing.assert_allclose(np.array(jac(q)), J, atol=1e-9, rtol=0)


def test_integrate_matches_pinocchio(any_robot, symbolic):
    integrate = symbolic.function("integrate")
    rng = np.random.default_rng(2)
    for scale in (1e-7, 1e-3, 0.5):
        q, v, _ = random_state(any_robot, rng)
        expected = pin.integrate(any_robot.model, q, scale * v)
        np.testing.assert_allclose(np.array(integrate(q, scale * v)).ravel(), expected, atol=1e-9, rtol=0)


def test_exact_hessian_is_available(any_robot, symbolic):
    q = ca.SX.sym("q", symbolic.nq)
    v = ca.SX.sym("v", symbolic.nv)
    energy = ca.sumsqr(symbolic.rnea(q, v, ca.DM.zeros(symbolic.nv)))
    H = ca.Function("H", [q, v], [ca.hessian(energy, ca.vertcat(q, v))[0]])
    x0 = pin.neutral(any_robot.model)
    value = np.array(H(x0, np.zeros(symbolic.nv)))
    assert value.shape == (symbolic.nq + symbolic.nv,) * 2 and np.all(np.isfinite(value))
    np.testing.assert_allclose(value, value.T, atol=1e-9)


def test_aba_matches_pinocchio(any_robot, symbolic):
    aba = symbolic.function("aba")
    rng = np.random.default_rng(3)
    data = any_robot.model.createData()
    for _ in range(5):
        q, v, tau = random_state(any_robot, rng)
        expected = pin.aba(any_robot.model, data, q, v, 10 * tau)
        np.testing.assert_allclose(np.array(aba(q, v, 10 * tau)).ravel(), expected, atol=1e-9, rtol=1e-9)
