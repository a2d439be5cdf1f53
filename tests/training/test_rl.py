import json
import warnings

import gymnasium as gym
import numpy as np
import pytest

import training.rl_environment  # noqa: F401  (registers suf/RobustStance-v1)
from training.cli.main import main
from training.rl_environment.env import RobustStanceEnv
from training.rl_environment.stance import StanceEnvParams, action_step, ik_targets, reward


@pytest.fixture(scope="module")
def env():
    return RobustStanceEnv()


def test_gymnasium_and_sb3_checkers_pass_without_a_warning_and_the_rollout_is_deterministic(env):
    from gymnasium.utils.env_checker import check_env as gym_check
    from stable_baselines3.common.env_checker import check_env as sb3_check

    e = gym.make("suf/RobustStance-v1")
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a checker's warning is a defect here
        gym_check(e.unwrapped, skip_render_check=True)
        sb3_check(RobustStanceEnv(), warn=True)
    assert isinstance(e.unwrapped, RobustStanceEnv) and env.action_space.shape == (9,)
    rollouts = []
    for _ in range(2):
        obs, _ = env.reset(seed=11)
        rewards = [env.step(np.linspace(-1, 1, 9) * (-1) ** k)[1] for k in range(3)]
        rollouts.append((obs, rewards, env.now.q.copy()))
    np.testing.assert_array_equal(rollouts[0][0], rollouts[1][0])
    assert rollouts[0][1] == rollouts[1][1]
    np.testing.assert_array_equal(rollouts[0][2], rollouts[1][2])


def test_a_broken_environment_fails_the_checkers():
    from gymnasium.utils.env_checker import check_env as gym_check

    class WrongObservation(RobustStanceEnv):
        def _obs(self):
            return super()._obs().astype(np.float64)[:-1]  # wrong shape and dtype

    with pytest.raises((AssertionError, ValueError)):
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            gym_check(WrongObservation(), skip_render_check=True)


def test_same_seed_same_rollout():
    def rollout(seed):
        e = RobustStanceEnv()
        obs, _ = e.reset(seed=seed)
        e.action_space.seed(seed)
        out = [obs]
        for _ in range(e.params.episode_steps):
            obs, r, term, trunc, info = e.step(e.action_space.sample())
            out += [obs, np.array([r])]
        return np.concatenate(out), info

    (a, ia), (b, ib) = rollout(3), rollout(3)
    assert np.array_equal(a, b) and ia["exact_suf"] == ib["exact_suf"]
    assert not np.array_equal(a, rollout(4)[0])


def test_feet_and_gripper_stay_put_and_the_reward_is_the_change_of_rho_best(env):
    env.reset(seed=1)
    first = env.now
    assert first.ik_residual < 1e-6 and not first.violations
    action = np.array([0.5, -0.5, 0.2, 0.3, -0.3, 0.1, 0, 0, 0], np.float32)
    _, r, term, trunc, _ = env.step(action)
    assert env.now.ik_residual < 1e-6 and not term and not trunc
    assert np.allclose(env.now.offset, action_step(action[:6], env.params))
    p = env.params
    penalty = min(p.ik_penalty * env.now.ik_residual, p.limit_penalty)
    expected = (env.now.suf - first.suf) / p.suf_scale - penalty
    assert r == pytest.approx(reward(first, env.now, p)) == pytest.approx(expected)
    # IK is a real solve: from a perturbed start it returns to the footholds and the target
    solved = env.ik.solve(env.now.q + 0.05, ik_targets(env.episode))
    assert solved.residual < 1e-6


def test_the_arm_moves_with_the_gripper_on_target_and_the_reward_is_the_best_force_suf_change(env):
    from trajopt.model.kinematics import frame_positions
    from trajopt.suf.best_forces import best_force_suf

    robot = env.robot
    env.reset(seed=5)
    before = env.now
    _, r, *_ = env.step(np.r_[np.zeros(6), 1.0, -1.0, 0.5])  # the arm alone
    now = env.now
    arm = 7 + np.array(robot.limb_joints(robot.spec.ee_frame))
    assert np.abs(now.q[arm] - before.q[arm]).max() > 1e-3  # the arm moved
    ee = frame_positions(robot, robot.model.createData(), now.q, (robot.spec.ee_frame,))[0]
    assert np.abs(ee - env.episode.target).max() < 1e-6 and now.ik_residual < 1e-6
    s = now.state
    best = best_force_suf(robot, s.q, s.contacts, s.mu, s.normals).rho
    assert now.suf == pytest.approx(best) and r == pytest.approx((now.suf - before.suf) / 10.0)


def test_last_step_carries_the_exact_rho_best():
    e = RobustStanceEnv()
    e.reset(seed=2)
    for _ in range(e.params.episode_steps):
        *_, trunc, info = e.step(np.zeros(9, np.float32))
    assert trunc and info["exact_suf"] == pytest.approx(e.now.suf) and info["exact_suf"] > 0


def test_render_and_html(tmp_path):
    e = RobustStanceEnv(render_mode="rgb_array")
    e.reset(seed=0)
    e.step(np.ones(9, np.float32))
    img = e.render()
    assert img.dtype == np.uint8 and img.ndim == 3 and img.shape[2] == 3 and img.std() > 0
    assert e.export_html(tmp_path / "episode.html").stat().st_size > 10_000


def test_bad_params_are_refused():
    with pytest.raises(ValueError, match="reward"):
        StanceEnvParams(reward="surrogate")  # the retired v0 rewards
    with pytest.raises(ValueError, match="fixed base"):
        RobustStanceEnv(robot="panda")


def test_rl_bench_writes_every_part_for_both_rewards(tmp_path):
    from bench.rl_step import PARTS, bench_rl_step, write_bench_rl_step

    result = bench_rl_step(steps=2, seed=1)
    names = [r["environment"] for r in result["rows"]]
    assert names == ["exact ρ_best reward", "ρ_best surrogate reward"]  # the shipped ρ_best network
    assert all(np.isfinite(r[p]) and r[p] > 0 for r in result["rows"] for p in PARTS)
    text = write_bench_rl_step(result, tmp_path / "s.md")
    assert "best-force SUF [ms]" in text and "Step: ρ_best surrogate reward" in text


def test_train_records_its_env_and_refuses_a_retired_reward_or_run(tmp_path):
    from surrogate.errors import CheckpointError
    from training.rl_agents.agents import load_run

    out = tmp_path / "run"
    argv = ["rl", "train", "--timesteps", "128", "--envs", "1", "--quiet"]
    assert main([*argv, "--out", str(out)]) == 0
    record = json.loads((out / "run.json").read_text())
    assert record["env_id"] == "suf/RobustStance-v1" and record["params"]["reward"] == "best"
    assert record["params"]["arm_null_space"] == 3
    assert main(["rl", "train", "--reward", "exact", "--out", str(tmp_path / "x")]) == 2
    assert main(["rl", "train", "--env", "v0", "--out", str(tmp_path / "x")]) == 2
    record["env_id"] = "suf/RobustStance-v0"
    (out / "run.json").write_text(json.dumps(record))
    with pytest.raises(CheckpointError, match="RobustStance-v0 is retired"):
        load_run(out)
