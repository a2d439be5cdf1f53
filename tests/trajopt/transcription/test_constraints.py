"""The per-knot CasADi constraint functions against numeric Pinocchio and the numeric SUF solver."""

import numpy as np
import pinocchio as pin
import pytest
from reference import heading, jacobians, pyramid

from trajopt.model.symbolic import SymbolicRobot
from trajopt.suf.affine import SufBatchSolver
from trajopt.transcription.constraints.contacts import contact_constraints, frame_positions
from trajopt.transcription.constraints.dynamics import dynamics_defect
from trajopt.transcription.constraints.end_effector import ee_pose_error
from trajopt.transcription.constraints.suf import suf_constraints


def _random_knot(robot, rng, contacts):
    pin.seed(int(rng.integers(2**31)))  # Pinocchio draws from its own generator: seed it from ``rng``
    q = pin.randomConfiguration(robot.model, -np.ones(robot.model.nq), np.ones(robot.model.nq))
    q = np.where(np.isfinite(q), q, 0.0)
    if robot.spec.floating_base:
        q[:3] = rng.normal(size=3)
        q[3:7] /= np.linalg.norm(q[3:7])
    nv = robot.model.nv
    q1 = pin.integrate(robot.model, q, 0.05 * rng.normal(size=nv))
    return (
        q,
        rng.normal(size=nv),
        q1,
        rng.normal(size=nv),
        rng.normal(size=robot.nj),
        rng.normal(size=3 * len(contacts)),
    )


@pytest.mark.parametrize("kind", ["inverse", "forward"])
def test_dynamics_defect_equals_pinocchio(any_robot, kind):
    robot, h = any_robot, 0.05
    contacts = robot.spec.contact_frames[:3]
    f = dynamics_defect(SymbolicRobot(robot), contacts, h, kind)
    rng = np.random.default_rng(0)
    model, data = robot.model, robot.model.createData()
    for _ in range(3):
        q, v, q1, v1, tau, lam = _random_knot(robot, rng, contacts)
        J_s, _ = jacobians(robot, q, contacts, robot.spec.ee_frame)
        generalised = np.r_[np.zeros(robot.n_base), tau] + J_s.T @ lam
        if kind == "inverse":
            dyn = pin.rnea(model, data, q, v, (v1 - v) / h) - generalised
        else:
            dyn = v1 - v - h * pin.aba(model, data, q, v, generalised)
        manifold = q1 - pin.integrate(model, q, h * v1)
        got = np.array(f(q, v, q1, v1, tau, lam)).ravel()
        np.testing.assert_allclose(got, np.r_[dyn, manifold], atol=1e-8)


def test_pyramid_rows_follow_the_base_heading(anymal):
    rng = np.random.default_rng(1)
    contacts = anymal.spec.contact_frames
    normals = np.array([[0.1, 0.0, 1.0], [0.0, 0.2, 1.0], [0.0, 0.0, 1.0], [-0.1, 0.1, 1.0]])
    normals /= np.linalg.norm(normals, axis=1)[:, None]
    f = contact_constraints(SymbolicRobot(anymal), contacts, normals, 0.6)
    q, *_, lam = _random_knot(anymal, rng, contacts)
    # away from the reference's switch of helper axis (heading within 0.1 of a normal)
    assert all(np.linalg.norm(np.cross(n, heading(q))) > 0.2 for n in normals)
    expected = np.concatenate(
        [pyramid(n, 0.6, heading(q)) @ lam[3 * c : 3 * c + 3] for c, n in enumerate(normals)]
    )
    np.testing.assert_allclose(np.array(f(q, lam)).ravel(), expected, atol=1e-10)


def test_frame_positions_and_ee_pose_equal_pinocchio(any_robot):
    robot = any_robot
    rng = np.random.default_rng(2)
    sym = SymbolicRobot(robot)
    frames = (*robot.spec.contact_frames, robot.spec.ee_frame)
    q, *_ = _random_knot(robot, rng, ())
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, q)
    fid = robot.model.getFrameId(robot.spec.ee_frame)
    expected = np.concatenate([data.oMf[robot.model.getFrameId(f)].translation for f in frames])
    np.testing.assert_allclose(np.array(frame_positions(sym, frames)(q)).ravel(), expected, atol=1e-10)
    R = data.oMf[fid].rotation
    p, err = ee_pose_error(sym, robot.spec.ee_frame, R)(q)
    np.testing.assert_allclose(np.array(p).ravel(), data.oMf[fid].translation, atol=1e-10)
    assert np.abs(np.array(err)).max() < 1e-10
    tilted = R @ pin.utils.rotate("x", 0.2)
    _, err = ee_pose_error(sym, robot.spec.ee_frame, tilted)(q)
    assert np.linalg.norm(np.array(err)) == pytest.approx(np.sin(0.2), rel=1e-6)


def test_suf_rows_hold_at_the_solvers_optimum_and_fail_beyond_it(any_robot, anymal_stances, panda_stances):
    robot = any_robot
    state = (anymal_stances if robot.spec.floating_base else panda_stances)[0]
    res = SufBatchSolver(robot).solve(state)
    assert res.ok
    f = suf_constraints(SymbolicRobot(robot), state.contacts, state.normals, state.mu, robot.spec.ee_frame)
    K = res.K_lambda_bar.ravel(order="F")
    g = np.array(f(state.q, state.tau, state.lam, res.rho, K)).ravel()
    nb = 3 * robot.n_base
    assert np.abs(g[:nb]).max(initial=0.0) < 1e-6  # base balance of the gains
    assert g[nb:].max() < 1e-6 * max(1.0, res.rho**2)  # every squared cone holds at ρ
    g_more = np.array(f(state.q, state.tau, state.lam, 1.05 * res.rho, 1.05 * K)).ravel()
    assert g_more[nb:].max() > 0  # 5 % more is outside some cone: ρ was the limit
