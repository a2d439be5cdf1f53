"""Trajectory optimisation (docs/DESIGN.md §4–5): build, solve, and re-check with Pinocchio."""

import json

import numpy as np
import pytest

from surrogate.errors import InvalidTask, PlanFailed, UnknownTask
from training.cli.main import main
from trajopt.transcription.chain import plan
from trajopt.transcription.judge import judge_result
from trajopt.transcription.problem import build_problem
from trajopt.transcription.solve import SolveOptions
from trajopt.transcription.tasks import TASKS, EETarget, get_task


@pytest.fixture(scope="module")
def pick_place_chain(anymal):
    return plan(anymal, get_task("pick-place"), "suf-exact", mesh=11).steps


def test_problem_is_inspectable_before_solving(anymal):
    problem = build_problem(anymal, get_task("pick-place"), "suf-exact", knots=6)
    names = [b.name for b in problem.blocks]
    assert names[0].startswith("dynamics") and "suf" in names and "stance feet" in names
    assert problem.layout["q"][1] == (25, 6) and problem.layout["K"][1] == (36, 5)
    assert problem.g.shape[0] == problem.lbg.size == problem.ubg.size
    np.testing.assert_array_equal(problem.unpack(problem.lbx, "q")[:, 0], problem.q_init)
    assert np.all(problem.unpack(problem.ubx, "v")[:, [0, -1]] == 0)


def test_bad_objective_and_task_are_rejected(anymal, panda):
    with pytest.raises(InvalidTask, match="feasible, torque, force-polytope"):
        build_problem(anymal, get_task("pick-place"), "fastest")
    with pytest.raises(InvalidTask, match="written for anymal_kinova"):
        build_problem(panda, get_task("pick-place"), "torque")
    with pytest.raises(UnknownTask, match="arm-line"):
        get_task("moonwalk")


@pytest.mark.slow
def test_torque_solution_has_small_pinocchio_defects(pick_place_chain):
    torque = pick_place_chain[1]
    assert torque.objective == "torque" and torque.success
    check = judge_result(torque, rho_star=False).validation
    assert check.dynamics_defect <= 1e-6
    assert check.configuration_defect <= 1e-6
    assert check.resimulation_gap <= 1e-6
    assert check.ee_error <= 1e-6 and check.foot_drift <= 1e-6
    assert check.pyramid_violation <= 1e-6
    assert all(v <= 1e-6 for v in check.limit_violation.values())


@pytest.mark.slow
def test_suf_exact_internal_rho_equals_post_hoc_suf(pick_place_chain):
    exact = pick_place_chain[-1]
    check = judge_result(exact, rho_star=False)
    np.testing.assert_allclose(exact.blocks["rho"].ravel(), check.affine, rtol=1e-4)


@pytest.mark.slow
def test_suf_exact_raises_mean_suf_over_torque(pick_place_chain):
    torque, exact = pick_place_chain[1], pick_place_chain[2]
    mean_torque = judge_result(torque, rho_star=False).affine_stats["mean"]
    mean_exact = judge_result(exact, rho_star=False).affine_stats["mean"]
    assert mean_exact > 1.15 * mean_torque


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(TASKS))
def test_every_task_solves_with_torque(name):
    from trajopt.model.robots import load_robot

    task = get_task(name)
    robot = load_robot(task.robot)
    result = plan(robot, task, "torque").final
    assert result.success, result.status
    check = judge_result(result, rho_star=False)
    assert check.validation.dynamics_defect <= 1e-6 and check.validation.ee_error <= 1e-6
    assert np.all(np.isfinite(check.affine))


@pytest.mark.slow
def test_forward_dynamics_option(anymal):
    result = plan(anymal, get_task("pick-place"), "torque", mesh=6, dynamics="forward").final
    assert result.success
    check = judge_result(result, rho_star=False).validation
    assert check.dynamics_defect <= 1e-6 and check.resimulation_gap <= 1e-6


def test_impossible_target_names_the_violated_constraint(anymal):
    task = get_task("pick-place").with_options(targets=(EETarget(1.0, (2.0, 0.0, 0.0)),))
    with pytest.raises(PlanFailed, match="EE position") as info:
        plan(anymal, task, "feasible", mesh=6, options=SolveOptions(max_iter=150))
    assert info.value.result.worst_constraints[0][1] > 1e-3


def test_plan_cli_writes_its_files(tmp_path, capsys):
    code = main(["plan", "--task", "arm-line", "--objective", "torque", "--out", str(tmp_path)])
    out = capsys.readouterr().out
    assert code == 0 and "exact SUF min / mean / max" in out
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["success"] and summary["max_defect"] <= 1e-6 and summary["knots"] == 11
    data = np.load(tmp_path / "trajectory.npz")
    assert data["q"].shape == (11, 7) and data["suf"].shape == (10,)
    np.testing.assert_allclose(summary["suf"]["mean"], np.mean(data["suf"]))
    assert (tmp_path / "suf.png").stat().st_size > 1000
    html = (tmp_path / "animation.html").read_text()
    assert "<html" in html.lower() and len(html) < 5_000_000


def test_plan_cli_fails_clearly(tmp_path, capsys):
    code = main(["plan", "--task", "footstep", "--robot", "panda", "--out", str(tmp_path)])
    assert code == 2 and "written for anymal_kinova" in capsys.readouterr().err


def test_interpolated_ee_targets():
    from trajopt.transcription.initial_guess import interpolated_ee_targets

    p0 = np.zeros(3)
    out = interpolated_ee_targets({4: np.array([0.4, 0, 0]), 6: np.array([0.4, 0.2, 0])}, p0, 8)
    np.testing.assert_allclose(out[:, 0], [0, 0.1, 0.2, 0.3, 0.4, 0.4, 0.4, 0.4])
    np.testing.assert_allclose(out[:, 1], [0, 0, 0, 0, 0, 0.1, 0.2, 0.2])


def test_initial_guess_tracks_the_targets(anymal):
    from trajopt.model.kinematics import frame_positions
    from trajopt.transcription.initial_guess import initial_guess

    problem = build_problem(anymal, get_task("pick-place"), "feasible", knots=6)
    Q = problem.unpack(initial_guess(problem), "q")
    data = anymal.model.createData()
    for k, target in problem.ee_targets.items():
        assert (
            np.linalg.norm(frame_positions(anymal, data, Q[:, k], (anymal.spec.ee_frame,))[0] - target) < 1e-4
        )
