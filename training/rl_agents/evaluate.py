"""``suf rl eval``: a policy's exact final SUF against references, and step times.

v0: the references are the nominal pose (no action), a random policy, the best of random
base poses and a one-knot ``suf-exact`` optimisation of the same stance; step times compare
both rewards. v1 (:func:`evaluate_v1`): nominal, random policy, the best of random postures
and a per-episode optimiser of the same posture variables (:mod:`training.rl_environment.posture`), all
by the exact ρ_best (DESIGN §3.5), and the policy's inference time per decision.

Every SUF reported here is exact (DESIGN §3.1, Clarabel), computed at the final state of
each seeded episode, never the network's prediction.
"""

from __future__ import annotations

import time

import numpy as np
from tqdm import tqdm

from surrogate.errors import InvalidConfig
from training.rl_environment.env import RobustStanceEnv
from training.rl_environment.stance import Episode, StanceEnvParams, exact_suf, stance_state
from trajopt.model.robots import Robot


def rollout(env: RobustStanceEnv, seed: int, policy) -> tuple[float, float]:
    """(exact final SUF, return) of one episode; ``policy(obs) -> action``."""
    obs, _ = env.reset(seed=seed)
    total, done, info = 0.0, False, {}
    while not done:
        obs, r, terminated, truncated, info = env.step(policy(obs))
        total += r
        done = terminated or truncated
    return float(info["exact_suf"]), total


def best_random_pose(env: RobustStanceEnv, seed: int, samples: int, rng: np.random.Generator) -> float:
    """Exact SUF of the best of ``samples`` base offsets drawn in the pose limits (and the nominal).

    A search baseline with the environment's own IK and minimum-norm forces: how much the
    base pose alone can buy in this episode.
    """
    from training.rl_environment.stance import move

    env.reset(seed=seed)
    e, limit = env.episode, np.asarray(env.params.pose_limit)
    best = exact_suf(env.solver, env.now.state) if not env.now.violations else 0.0
    for _ in range(samples):
        o = move(env.robot, env.ik, e, rng.uniform(-1, 1, 6) * limit, e.q_nominal, env.params,
                 env.surrogate, env.solver)  # fmt: skip
        if o.ik_residual < 1e-6 and not o.violations:
            best = max(best, exact_suf(env.solver, o.state))
    return best


def reference_optimum(robot: Robot, episode: Episode, duration: float = 2.0) -> dict:
    """``suf-exact`` on a 3-knot task holding the episode's target at knot 1 (feet fixed).

    Returns the exact SUF at knot 1 with the optimiser's own forces (``own_forces``) and
    with the environment's minimum-norm static forces at the same configuration
    (``min_norm_forces``), and the wall time.
    """
    from surrogate.errors import PlanFailed
    from trajopt.transcription.chain import plan
    from trajopt.transcription.judge import judge_result
    from trajopt.transcription.tasks import EETarget, Task

    task = Task(name="robust-stance", robot=robot.name, duration=duration, knots=3,
                targets=(EETarget(0.5, tuple(float(x) for x in episode.target_offset)),),
                slope_deg=episode.slope_deg, mu=episode.mu)  # fmt: skip
    start = time.perf_counter()
    try:
        result = plan(robot, task, "suf-exact").final
    except PlanFailed as exc:
        return {"status": exc.result.status, "own_forces": np.nan, "min_norm_forces": np.nan,
                "seconds": time.perf_counter() - start}  # fmt: skip
    check = judge_result(result, rho_star=False)
    from trajopt.suf.affine import SufBatchSolver

    state = stance_state(robot, result.trajectory.q[1], episode)
    min_norm = exact_suf(SufBatchSolver(robot), state)
    return {"status": result.status, "own_forces": float(check.affine[1]), "min_norm_forces": min_norm,
            "seconds": time.perf_counter() - start}  # fmt: skip


def step_time(params: StanceEnvParams, reward: str, steps: int = 300, seed: int = 0) -> float:
    """Median seconds per ``env.step`` with random actions (resets excluded)."""
    import dataclasses

    env = RobustStanceEnv(dataclasses.replace(params, reward=reward))
    env.reset(seed=seed)
    env.action_space.seed(seed)
    times = []
    for _ in range(steps):
        a = env.action_space.sample()
        t0 = time.perf_counter()
        _, _, term, trunc, _ = env.step(a)
        times.append(time.perf_counter() - t0)
        if term or trunc:
            env.reset(seed=seed + len(times))
    return float(np.median(times))


def suf_time(params: StanceEnvParams, states: int = 200, seed: int = 0) -> dict:
    """Median seconds of the SUF alone on states the environment visits: surrogate vs exact solve."""
    from training.rl_environment.stance import predicted_suf

    env = RobustStanceEnv(params)
    env.reset(seed=seed)
    env.action_space.seed(seed)
    visited = []
    while len(visited) < states:
        _, _, term, trunc, _ = env.step(env.action_space.sample())
        if env.now.state is not None and not env.now.violations:
            visited.append(env.now.state)
        if term or trunc:
            env.reset(seed=seed + len(visited))
    timed = {}
    for name, fn in (("surrogate", lambda s: predicted_suf(env.surrogate, env.robot, s)),
                     ("exact", lambda s: exact_suf(env.solver, s))):  # fmt: skip
        times = []
        for s in visited:
            t0 = time.perf_counter()
            fn(s)
            times.append(time.perf_counter() - t0)
        timed[name] = float(np.median(times))
    return timed


def evaluate(model, params: StanceEnvParams, episodes: int, seed: int, reference_episodes: int,
             progress: bool = True, search_samples: int = 100) -> dict:  # fmt: skip
    """Per-episode exact final SUF of policy, nominal and random; the reference on the first episodes."""
    env = RobustStanceEnv(params)
    for name in ("observation_space", "action_space"):
        ours, theirs = getattr(env, name).shape, getattr(model, name).shape
        if ours != theirs:
            raise InvalidConfig(f"the policy's {name} {theirs} does not match the environment's {ours}")
    rng = np.random.default_rng(seed)
    rows = []
    for i in tqdm(range(episodes), desc="rl eval", unit="episode", disable=not progress):
        s = seed + i
        trained, ret = rollout(env, s, lambda o: model.predict(o, deterministic=True)[0])
        nominal, _ = rollout(env, s, lambda o: np.zeros(6, np.float32))
        randomly, _ = rollout(env, s, lambda o: rng.uniform(-1, 1, 6).astype(np.float32))
        row = {"seed": s, "policy": trained, "return": ret, "nominal": nominal, "random": randomly,
               "slope_deg": env.episode.slope_deg, "mu": env.episode.mu}  # fmt: skip
        if search_samples:
            row["best random pose"] = best_random_pose(env, s, search_samples, rng)
        if i < reference_episodes:
            env.reset(seed=s)
            row["reference"] = reference_optimum(env.robot, env.episode)
        rows.append(row)
    return {"episodes": rows, "step_time_surrogate": step_time(params, "surrogate"),
            "step_time_exact": step_time(params, "exact"), "suf_time": suf_time(params)}  # fmt: skip


def time_to_return(run_a, run_b) -> dict:
    """Wall time at which each run's smoothed return first reaches the lower of their final levels."""
    from training.rl_agents.agents import episodes, smoothed

    curves = {}
    for name, run in (("a", run_a), ("b", run_b)):
        t, r, _ = episodes(run)
        curves[name] = (t, smoothed(r))
    level = min(c[1][-1] for c in curves.values())
    out = {"level": float(level)}
    for name, (t, s) in curves.items():
        hit = np.flatnonzero(s >= level)
        out[name] = float(t[hit[0]]) if hit.size else float("nan")
    return out


def inference_time(model, obs: np.ndarray, repeats: int = 200) -> float:
    """Median seconds of one deterministic ``model.predict`` on one observation."""
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        model.predict(obs, deterministic=True)
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def evaluate_v1(model, params: StanceEnvParams, episodes: int, seed: int, search_samples: int = 100,
                optimiser_evaluations: int = 600, progress: bool = True) -> dict:  # fmt: skip
    """Per-episode exact final ρ_best of policy, nominal, random policy, random postures and the optimiser."""
    from training.rl_environment.env import RobustStanceV1
    from training.rl_environment.posture import optimise_posture, random_postures

    env = RobustStanceV1(params)
    for name in ("observation_space", "action_space"):
        ours, theirs = getattr(env, name).shape, getattr(model, name).shape
        if ours != theirs:
            raise InvalidConfig(f"the policy's {name} {theirs} does not match the environment's {ours}")
    dims = env.action_space.shape[0]
    rng = np.random.default_rng(seed)
    rows = []
    for i in tqdm(range(episodes), desc="rl eval v1", unit="episode", disable=not progress):
        s = seed + i
        trained, ret = rollout(env, s, lambda o: model.predict(o, deterministic=True)[0])
        nominal, _ = rollout(env, s, lambda o: np.zeros(dims, np.float32))
        randomly, _ = rollout(env, s, lambda o: rng.uniform(-1, 1, dims).astype(np.float32))
        env.reset(seed=s)
        e = env.episode
        search = random_postures(env.robot, env.ik, e, env.params, search_samples, rng, dims)
        best = optimise_posture(env.robot, env.ik, e, env.params, optimiser_evaluations, dims=dims)
        rows.append({"seed": s, "policy": trained, "return": ret, "nominal": nominal, "random": randomly,
                     "best random posture": search.rho, "optimiser": best.rho,
                     "optimiser seconds": best.seconds, "optimiser evaluations": best.evaluations,
                     "slope_deg": e.slope_deg, "mu": e.mu})  # fmt: skip
    obs, _ = env.reset(seed=seed)
    return {"episodes": rows, "inference_s": inference_time(model, obs), "step_time": step_time_v1(params)}


def step_time_v1(params: StanceEnvParams, steps: int = 300, seed: int = 0) -> float:
    """Median seconds per v1 ``env.step`` with random actions (the params' own reward)."""
    from training.rl_environment.env import RobustStanceV1

    env = RobustStanceV1(params)
    env.reset(seed=seed)
    env.action_space.seed(seed)
    times = []
    for _ in range(steps):
        a = env.action_space.sample()
        t0 = time.perf_counter()
        _, _, term, trunc, _ = env.step(a)
        times.append(time.perf_counter() - t0)
        if term or trunc:
            env.reset(seed=seed + len(times))
    return float(np.median(times))


def v1_summary(result: dict) -> dict:
    """Shares and counts of a v1 evaluation: how often and by how much the policy beats nominal."""
    rows = result["episodes"]
    col = {k: np.array([r[k] for r in rows], float) for k in ("policy", "nominal", "optimiser",
                                                              "best random posture", "random")}  # fmt: skip
    headroom = col["optimiser"] - col["nominal"]
    gain = col["policy"] - col["nominal"]
    return {
        "episodes": len(rows),
        "policy beats nominal": int((gain > 0).sum()),
        "policy gain mean [N]": float(gain.mean()),
        "optimiser gain mean [N]": float(headroom.mean()),
        "share of optimiser gain": float(gain.sum() / headroom.sum()) if headroom.sum() > 0 else float("nan"),
        "policy ≥ best random posture": int((col["policy"] >= col["best random posture"]).sum()),
        "optimiser seconds mean": float(np.mean([r["optimiser seconds"] for r in rows])),
    }
