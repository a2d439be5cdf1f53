"""Coarse-to-fine warm starts: interpolation onto a finer mesh, its consistency, the refined chain."""

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest

from surrogate.errors import InvalidConfig, InvalidTask
from trajopt.model.contacts import stance_rows
from trajopt.model.kinematics import inverse_dynamics, stance_jacobians
from trajopt.model.robots import load_robot
from trajopt.transcription.builder import Builder
from trajopt.transcription.chain import plan
from trajopt.transcription.problem import build_problem
from trajopt.transcription.refine import consistent_dynamics, interpolate_blocks, interpolate_duals
from trajopt.transcription.solve import Duals, solve
from trajopt.transcription.tasks import get_task


@pytest.fixture(scope="module")
def coarse():
    robot = load_robot("anymal_kinova")
    return robot, plan(robot, get_task("pick-place"), "torque", mesh=5).final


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
    refined = plan(robot, task, "torque", mesh=(5, 9))
    solves = [(r.problem.knots, r.objective) for r in refined.steps]
    assert solves == [(5, "feasible"), (5, "torque"), (9, "torque")]
    assert refined.levels == refined.steps[1:] and refined.final is refined.levels[-1]
    assert all(r.success for r in refined.steps)
    assert refined.ipopt_time == pytest.approx(sum(r.wall_time for r in refined.steps))
    assert refined.wall_time >= refined.ipopt_time
    restored = plan(robot, task, "torque", mesh=(5, 9), refine_start="restore")
    assert [(r.problem.knots, r.objective) for r in restored.steps[2:]] == [(9, "feasible"), (9, "torque")]
    assert restored.levels == [restored.steps[1], restored.steps[3]]
    for bad in ((9, 5), (2, 9), ()):
        with pytest.raises(InvalidTask, match="levels"):
            plan(robot, task, "torque", mesh=bad)
    with pytest.raises(InvalidTask, match="starts from one of"):
        plan(robot, task, "torque", mesh=(5, 9), refine_start="multipliers")


@pytest.fixture(scope="module")
def suf_meshes():
    """suf-exact on pick-place at 11 and 21 knots, each from its own chain."""
    robot = load_robot("anymal_kinova")
    task = get_task("pick-place")
    coarse, fine = (plan(robot, task, "suf-exact", mesh=m).final for m in (11, 21))
    return robot, task, coarse, fine


def test_duals_onto_the_same_mesh_are_the_solves_own(suf_meshes):
    _, _, coarse, _ = suf_meshes
    duals = interpolate_duals(coarse, coarse.problem)
    np.testing.assert_allclose(duals.g, coarse.duals.g, rtol=0, atol=1e-12)
    np.testing.assert_allclose(duals.x, coarse.duals.x, rtol=0, atol=1e-12)


def test_interpolated_duals_scale_with_the_mesh_as_their_blocks_say(suf_meshes):
    """Path rows by the step ratio, costate rows kept: the scale that best maps the interpolated
    multipliers onto the fine solve's own is nearer (in log) to 1 than to the other scaling.

    The best-fit factor ``c = mapped·actual / mapped·mapped`` measures the scaling alone; the two
    solves' multipliers also differ in pattern (relative errors of 0.6 here), which flips a norm
    comparison with round-off. Measured on these meshes: c = 1.16 on the SUF rows and 0.79 on the
    integration rows (the threshold is √2 and 1/√2). The EE target's three multipliers are left
    out: from 11 to 21 knots their c is 0.67, nearer the other scaling (DESIGN §4.2)."""
    _, _, coarse, fine = suf_meshes
    duals = interpolate_duals(coarse, fine.problem)
    ratio = (coarse.problem.knots - 1) / (fine.problem.knots - 1)
    kinds = {"suf": [], "costate": []}
    for block in fine.problem.blocks:
        rows = np.arange(block.start, block.stop).reshape(len(block.knots) or 1, -1)
        if block.name == "suf":
            kinds["suf"].append(rows.ravel())
        elif block.name.startswith("dynamics"):
            kinds["costate"].append(rows[:, slice(*block.costate_rows)].ravel())
    for kind, rows in kinds.items():
        rows = np.concatenate(rows)
        mapped, actual = duals.g[rows], fine.duals.g[rows]
        other = 1 / ratio if kind == "suf" else ratio  # the other scaling, relative to the mapped one
        c = mapped @ actual / (mapped @ mapped)
        assert c > 0 and abs(np.log(c)) < abs(np.log(c) - np.log(other)), (kind, c)


def test_a_dual_warm_start_at_a_solution_stays_there(suf_meshes):
    """Restarted from its own solution and multipliers, IPOPT stops within a few iterations at the
    same point; wrong signs or scales of the multipliers would send it off."""
    robot, task, _, fine = suf_meshes
    problem = build_problem(robot, task, "suf-exact", 21)
    again = solve(problem, None, fine.x, interpolate_duals(fine, problem))
    assert again.success and again.iterations <= 5
    np.testing.assert_allclose(again.cost, fine.cost, rtol=1e-6)
    np.testing.assert_allclose(again.blocks["rho"], fine.blocks["rho"], atol=1e-4)
    with pytest.raises(InvalidConfig, match="multipliers' shapes"):
        solve(problem, None, None, Duals(fine.duals.g[:-1], fine.duals.x))


def test_a_block_must_split_evenly_over_its_knots():
    b = Builder()
    x = b.variable("x", 5, 1)
    with pytest.raises(ValueError, match="do not split over 2 knots"):
        b.constrain("odd", x, 0.0, 0.0, knots=(0, 1))
    b.constrain("even", ca.vertcat(x, x[0]), 0.0, 0.0, knots=(0, 1))
    assert b.blocks[0].rows_per_knot == 3
