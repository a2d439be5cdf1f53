"""Coarse-to-fine warm starts: interpolation onto a finer mesh, its consistency, the refined chain."""

import numpy as np
import pinocchio as pin
import pytest

from surrogate.errors import InvalidTask
from trajopt.model.contacts import stance_rows
from trajopt.model.kinematics import inverse_dynamics, stance_jacobians
from trajopt.model.robots import load_robot
from trajopt.transcription.problem import build_problem
from trajopt.transcription.refine import consistent_dynamics, interpolate_blocks, plan_refined
from trajopt.transcription.solve import plan
from trajopt.transcription.tasks import get_task


@pytest.fixture(scope="module")
def coarse():
    robot = load_robot("anymal_kinova")
    return robot, plan(robot, get_task("pick-place"), "torque", 5)[-1]


def test_interpolation_keeps_the_coarse_knots_and_unit_quaternions(coarse):
    robot, result = coarse
    fine = build_problem(robot, get_task("pick-place"), "torque", 9)
    blocks = interpolate_blocks(result, fine)
    assert blocks["q"].shape == (robot.model.nq, 9) and blocks["tau"].shape == (robot.nj, 8)
    np.testing.assert_allclose(blocks["q"][:, ::2], result.blocks["q"], atol=1e-12)  # every other fine knot
    np.testing.assert_allclose(blocks["lam"][:, ::2], result.blocks["lam"], atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(blocks["q"][3:7], axis=0), 1.0, atol=1e-12)
    mid = blocks["q"][:, 1]
    assert not np.allclose(mid, blocks["q"][:, 0]) and not np.allclose(mid, blocks["q"][:, 2])


def test_consistent_dynamics_closes_the_configuration_defect_and_balances_the_base(coarse):
    robot, result = coarse
    fine = build_problem(robot, get_task("pick-place"), "torque", 9)
    out = consistent_dynamics(fine, interpolate_blocks(result, fine))
    model, data, h = robot.model, robot.model.createData(), fine.task.step
    Q, V, lam, tau = out["q"], out["v"], out["lam"], out["tau"]
    contacts = robot.spec.contact_frames
    for k in range(fine.knots - 1):
        np.testing.assert_allclose(pin.integrate(model, Q[:, k], h * V[:, k + 1]), Q[:, k + 1], atol=1e-10)
        J = np.zeros((3 * len(contacts), model.nv))
        J[stance_rows(contacts, fine.stance(k))] = stance_jacobians(robot, data, Q[:, k], fine.stance(k),
                                                                    robot.spec.ee_frame).J_s  # fmt: skip
        residual = inverse_dynamics(robot, data, Q[:, k], V[:, k], (V[:, k + 1] - V[:, k]) / h, J, lam[:, k])
        assert np.abs(residual[:6]).max() < 1e-8  # Pinocchio's RNEA: the base is balanced
        np.testing.assert_allclose(residual[6:], tau[:, k], atol=1e-9)


def test_refined_plan_solves_every_level_and_refuses_bad_levels():
    robot = load_robot("anymal_kinova")
    task = get_task("pick-place")
    refined = plan_refined(robot, task, "torque", (5, 9))
    assert [r.problem.knots for r in refined.chain] == [5, 5]
    assert [r.problem.knots for r in refined.restorations] == [9] and refined.restorations[
        0
    ].objective == "feasible"
    assert refined.final.problem.knots == 9 and refined.final.success and refined.final.objective == "torque"
    solves = (*refined.chain, *refined.restorations, *refined.refined)
    assert refined.ipopt_time == pytest.approx(sum(r.wall_time for r in solves))
    for bad in ((9, 5), (2, 9), ()):
        with pytest.raises(InvalidTask, match="levels"):
            plan_refined(robot, task, "torque", bad)
