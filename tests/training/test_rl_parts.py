"""The environment's parts: compiled IK, configuration features, ρ_best labels, posture baselines, eval."""

import json

import casadi as ca
import numpy as np
import pytest

import training.rl_environment  # noqa: F401  (registers the environments)
from surrogate.errors import InvalidConfig
from surrogate.features import CONFIGURATION_VERSION, FeatureSpec, features_casadi, features_numpy
from training.cli.main import main
from training.rl_environment.env import RobustStanceEnv
from training.rl_environment.ik import CompiledIK, _blocks
from training.rl_environment.posture import (
    optimise_posture,
    posture_configuration,
    posture_value,
    random_postures,
)
from training.rl_environment.stance import StanceEnvParams, best_suf, ik_targets
from trajopt.model.kinematics import frame_positions
from trajopt.model.robots import load_robot


@pytest.fixture(scope="module")
def env():
    return RobustStanceEnv()


def test_compiled_ik_lands_feet_and_gripper_by_pinocchio_and_stops_on_stagnation(env):
    robot = env.robot
    env.reset(seed=21)
    rng = np.random.default_rng(0)
    data = robot.model.createData()
    frames = (*robot.spec.contact_frames, robot.spec.ee_frame)
    for _ in range(5):
        q0 = env.now.q.copy()
        q0[7:] += rng.normal(0, 0.1, robot.nj)
        solved = env.ik.solve(q0, ik_targets(env.episode))
        reached = frame_positions(robot, data, solved.q, frames)  # Pinocchio, not the compiled kinematics
        assert np.abs(reached.ravel() - ik_targets(env.episode)).max() < 1e-8
        assert solved.residual < 1e-8 and np.array_equal(solved.q[:7], q0[:7])
    unreachable = ik_targets(env.episode) + np.r_[np.zeros(12), 5.0, 0.0, 0.0]  # gripper 5 m away
    stuck = env.ik.solve(env.now.q, unreachable, max_calls=8)
    assert stuck.residual > 1.0 and stuck.calls < 8  # stopped because the error stopped falling


def test_ik_blocks_are_the_limbs_and_a_fixed_base_is_refused():
    robot = load_robot("anymal_kinova")
    frames = (*robot.spec.contact_frames, robot.spec.ee_frame)
    blocks = _blocks(robot, frames)
    assert sorted(i for ids, _ in blocks for i in ids) == list(range(5)) and len(blocks) == 5
    assert sum(len(j) for _, j in blocks) == robot.nj
    # frames on one limb share joints and are solved as one block
    shared = _blocks(robot, (robot.spec.ee_frame, robot.spec.ee_frame))
    assert len(shared) == 1 and shared[0][0] == [0, 1]
    with pytest.raises(InvalidConfig, match="fixed base"):
        CompiledIK(load_robot("panda"))


def test_the_arm_null_space_leaves_the_gripper_still(env):
    env.reset(seed=4)
    q = env.now.q
    basis = env.ik.arm_null_space(q, 3)
    J = np.asarray(env.ik.arm_jacobian(q))
    assert basis.shape == (6, 3) and np.abs(J @ basis).max() < 1e-9
    np.testing.assert_allclose(basis.T @ basis, np.eye(3), atol=1e-12)


def test_configuration_features_ignore_forces_and_match_casadi():
    spec = FeatureSpec(18, 4, True, CONFIGURATION_VERSION)
    assert spec.dim == 18 + 3 + 16 + 1 == len(spec.names()) and not any(
        "tau" in n or "lam" in n for n in spec.names()
    )
    rng = np.random.default_rng(1)
    q = np.r_[rng.normal(size=3), rng.normal(size=4), rng.normal(size=18)]
    q[3:7] /= np.linalg.norm(q[3:7])
    normals, mask = rng.normal(size=(4, 3)), np.array([1.0, 1.0, 0.0, 1.0])
    a = features_numpy(spec, q, rng.normal(size=18), rng.normal(size=12), mask, normals, 0.7)
    b = features_numpy(spec, q, rng.normal(size=18), rng.normal(size=12), mask, normals, 0.7)
    np.testing.assert_array_equal(a, b)  # τ and λ do not enter
    sym = features_casadi(spec, ca.DM(q), ca.DM(np.zeros(18)), ca.DM(np.zeros(12)), mask, normals, 0.7)
    np.testing.assert_allclose(np.asarray(sym).ravel(), a, atol=1e-14)
    with pytest.raises(ValueError, match="feature version"):
        FeatureSpec(18, 4, True, "forces-v9")


def test_best_labels_are_the_best_force_suf_and_not_below_the_static_affine(tmp_path):
    from datagen.storage import read_dataset
    from trajopt.suf.best_forces import best_force_suf

    out = tmp_path / "best"
    argv = ["datagen", "--robot", "anymal_kinova", "--source", "stances", "--samples", "12",
            "--label", "best", "--seed", "5", "--workers", "1", "--quiet", "--out", str(out)]  # fmt: skip
    assert main(argv) == 0
    table, manifest = read_dataset(out)
    rows = table.to_pylist()
    assert manifest["counts"]["best_status"] == {"solved": 12}
    robot = load_robot("anymal_kinova")
    from datagen.labels import state_from_row

    for row in rows[:4]:
        s = state_from_row(robot, row)
        assert row["rho_best"] == pytest.approx(best_force_suf(robot, s.q, s.contacts, s.mu, s.normals).rho)
        if not np.any(row["v"]):  # a static row: its own forces are one choice among those ρ_best has
            assert row["rho_best"] >= row["rho"] - 1e-5


def test_posture_baselines_never_fall_below_nominal_and_value_is_the_exact_best_force_suf(env):
    env.reset(seed=33)
    e, p = env.episode, env.params
    nominal = posture_value(env.robot, env.ik, e, p, np.zeros(9))
    q, residual = posture_configuration(env.robot, env.ik, e, p, np.zeros(9))
    assert residual < 1e-8 and nominal == pytest.approx(best_suf(env.robot, q, e).rho) and nominal > 0
    search = random_postures(env.robot, env.ik, e, p, 5, np.random.default_rng(0))
    best = optimise_posture(env.robot, env.ik, e, p, evaluations=60)
    assert search.rho >= nominal and best.rho >= nominal and best.evaluations <= 61
    assert posture_value(env.robot, env.ik, e, p, best.posture) == pytest.approx(best.rho)


def test_the_rewards_need_the_right_checkpoint():
    with pytest.raises(InvalidConfig, match="reward must be one of"):
        StanceEnvParams(reward="exact")
    with pytest.raises(InvalidConfig, match="target 'best'"):
        RobustStanceEnv(StanceEnvParams(reward="best-surrogate", checkpoint="checkpoints/anymal_kinova"))
    assert RobustStanceEnv().surrogate is None  # the exact reward loads no network


def test_the_shipped_rho_best_network_steps_and_reports_the_exact_value():
    e = RobustStanceEnv(reward="best-surrogate")
    obs, _ = e.reset(seed=8)
    assert obs.shape == e.observation_space.shape == (29,)
    for _ in range(e.params.episode_steps):
        *_, trunc, info = e.step(np.full(9, 0.05, np.float32))
    exact = best_suf(e.robot, e.now.q, e.episode).rho
    assert trunc and info["exact_suf"] == pytest.approx(exact) and info["suf_pred"] == e.now.suf
    assert abs(info["suf_pred"] - exact) < 0.2 * exact  # a network of ρ_best, not of something else


def test_eval_and_curves_from_two_seeds(tmp_path, capsys):
    runs = []
    for seed in (0, 1):
        out = tmp_path / f"v1-{seed}"
        argv = [
            "rl",
            "train",
            "--timesteps",
            "128",
            "--envs",
            "1",
            "--quiet",
            "--seed",
            str(seed),
        ]
        assert main([*argv, "--out", str(out)]) == 0
        runs.append(str(out))
    assert list((tmp_path / "v1-0").glob("events.out.tfevents.*"))  # TensorBoard beside the CSV
    argv = [
        "rl",
        "eval",
        runs[0],
        "--episodes",
        "2",
        "--search-samples",
        "3",
        "--optimiser-evaluations",
        "20",
    ]
    assert main([*argv, "--quiet"]) == 0
    ev = json.loads((tmp_path / "v1-0" / "eval.json").read_text())
    for row in ev["episodes"]:
        nominal = row["nominal"] - 1e-6  # the rollout's nominal: 25 IK re-solves, not one
        assert row["optimiser"] >= nominal > 0 and row["best random posture"] >= nominal
    assert ev["summary"]["episodes"] == 2 and ev["inference_s"] > 0
    assert "optimiser" in (tmp_path / "v1-0" / "card.md").read_text()
    assert main(["rl", "curves", *runs, "--out", str(tmp_path / "curves.png")]) == 0
    csv = (tmp_path / "curves.csv").read_text().splitlines()
    assert csv[0] == "algo,steps,mean,std" and all(line.startswith("PPO,") for line in csv[1:])


def test_the_shipped_policy_is_hash_checked_and_acts_within_bounds(tmp_path):
    import shutil

    from surrogate.errors import CheckpointError
    from training.rl_agents.agents import load_run

    model, params, record = load_run("checkpoints/rl-ppo-v1")
    assert (
        record["env_id"] == "suf/RobustStance-v1"
        and params.reward == "best"
        and record["timesteps"] == 100_000
    )
    env = RobustStanceEnv(params)
    obs, _ = env.reset(seed=10_000)
    action, _ = model.predict(obs, deterministic=True)
    assert action.shape == (9,) and np.all(np.abs(action) <= 1 + 1e-6)
    copy = tmp_path / "run"
    shutil.copytree("checkpoints/rl-ppo-v1", copy)
    data = bytearray((copy / "model.zip").read_bytes())
    data[-100] ^= 0xFF
    (copy / "model.zip").write_bytes(bytes(data))
    with pytest.raises(CheckpointError, match="differs|not a policy"):
        load_run(copy)
