"""The one chain path: ``plan`` with its mesh and start, and the configured objective it plans with."""

import numpy as np
import pytest

from surrogate.errors import InvalidTask, PlanFailed
from trajopt.model.robots import load_robot
from trajopt.transcription.chain import plan
from trajopt.transcription.objectives.configured import ConfiguredObjective
from trajopt.transcription.problem import build_problem
from trajopt.transcription.solve import SolveOptions
from trajopt.transcription.surrogate_binding import load_surrogate
from trajopt.transcription.tasks import get_task


@pytest.fixture(scope="module")
def panda():
    return load_robot("panda")


@pytest.fixture(scope="module")
def torque_plan(panda):
    return plan(panda, get_task("arm-line"), "torque", mesh=6)


def test_a_plan_runs_the_objectives_chain_each_from_the_last(torque_plan):
    assert [(r.objective, r.problem.knots) for r in torque_plan.steps] == [("feasible", 6), ("torque", 6)]
    assert torque_plan.levels == [torque_plan.final] and torque_plan.final.success
    assert torque_plan.objective == ConfiguredObjective("torque")


def test_a_start_from_an_earlier_plan_replaces_the_chain(panda, torque_plan):
    task = get_task("arm-line")
    direct = plan(panda, task, "suf-exact", mesh=6)
    resumed = plan(panda, task, "suf-exact", mesh=6, start_from=torque_plan)
    assert [r.objective for r in resumed.steps] == ["feasible", "torque", "suf-exact"]
    assert resumed.steps[:2] == torque_plan.steps  # the start's solves, not new ones
    assert resumed.final.iterations == direct.final.iterations
    np.testing.assert_array_equal(resumed.final.x, direct.final.x)  # the same warm start, the same solve
    assert resumed.ipopt_time == pytest.approx(torque_plan.ipopt_time + resumed.final.wall_time)


def test_a_start_on_another_mesh_is_refused(panda, torque_plan):
    with pytest.raises(InvalidTask, match="cannot start from one on 6"):
        plan(panda, get_task("arm-line"), "suf-exact", mesh=8, start_from=torque_plan)


def test_a_failed_solve_raises_with_its_result(panda):
    with pytest.raises(PlanFailed) as caught:
        plan(panda, get_task("arm-line"), "torque", mesh=6, options=SolveOptions(max_iter=1))
    assert caught.value.result.objective == "feasible" and not caught.value.result.success


def test_the_configured_objective_checks_its_settings(panda):
    surrogate = load_surrogate(panda, "checkpoints/panda")
    with pytest.raises(InvalidTask, match="suf-exact objective takes no surrogate"):
        ConfiguredObjective("suf-exact", surrogate=surrogate)
    with pytest.raises(InvalidTask, match="needs a surrogate"):
        ConfiguredObjective("suf-surrogate")
    with pytest.raises(InvalidTask, match="surrogate form must be one of"):
        ConfiguredObjective("suf-surrogate", surrogate=surrogate, form="stacked")
    with pytest.raises(InvalidTask, match="takes no option directions"):
        ConfiguredObjective("suf-exact", {"directions": 12})
    with pytest.raises(InvalidTask, match="unknown objective"):
        ConfiguredObjective("fastest")
    options = {"motion_weight": 0.5}
    configured = ConfiguredObjective("suf-exact", options)
    options["motion_weight"] = 2.0  # the configured value keeps its own copy
    assert build_problem(panda, get_task("arm-line"), configured, knots=4).options == {"motion_weight": 0.5}
    assert ConfiguredObjective.plain(configured) is configured
    assert ConfiguredObjective.plain("torque") == ConfiguredObjective("torque")


@pytest.mark.slow
def test_a_refined_plan_keeps_the_configured_form(panda):
    """The lifted form of a learned cost refines too: each level has its layer variables."""
    surrogate = load_surrogate(panda, "checkpoints/panda")
    surrogate = surrogate.with_planning(kappa=0.0, trust_weight=0.0, members=1)
    lifted = ConfiguredObjective("suf-surrogate", surrogate=surrogate, form="lifted")
    refined = plan(panda, get_task("arm-line"), lifted, mesh=(4, 6))
    assert [r.problem.knots for r in refined.levels] == [4, 6]
    assert all(r.success and "surrogate_z0" in r.problem.layout for r in refined.levels)
