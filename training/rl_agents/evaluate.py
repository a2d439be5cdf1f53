"""``suf rl eval``: a policy's exact final ρ_best against references, and step times.

The references are the nominal pose (no action), a random policy, the best of random
postures and a per-episode optimiser of the same posture variables
(:mod:`training.rl_environment.posture`), all by the exact ρ_best (DESIGN §3.5), computed at
the final state of each seeded episode, never the network's prediction; and the policy's
inference time per decision.
"""

from __future__ import annotations

import time

import numpy as np
from tqdm import tqdm

from surrogate.errors import InvalidConfig
from training.rl_environment.env import RobustStanceEnv
from training.rl_environment.stance import StanceEnvParams


def rollout(env: RobustStanceEnv, seed: int, policy) -> tuple[float, float]:
    """(exact final ρ_best, return) of one episode; ``policy(obs) -> action``."""
    obs, _ = env.reset(seed=seed)
    total, done, info = 0.0, False, {}
    while not done:
        obs, r, terminated, truncated, info = env.step(policy(obs))
        total += r
        done = terminated or truncated
    return float(info["exact_suf"]), total


def inference_time(model, obs: np.ndarray, repeats: int = 200) -> float:
    """Median seconds of one deterministic ``model.predict`` on one observation."""
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        model.predict(obs, deterministic=True)
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def evaluate(model, params: StanceEnvParams, episodes: int, seed: int, search_samples: int = 100,
             optimiser_evaluations: int = 600, progress: bool = True) -> dict:  # fmt: skip
    """Per-episode exact final ρ_best of policy, nominal, random policy, random postures and the optimiser."""
    from training.rl_environment.posture import optimise_posture, random_postures

    env = RobustStanceEnv(params)
    for name in ("observation_space", "action_space"):
        ours, theirs = getattr(env, name).shape, getattr(model, name).shape
        if ours != theirs:
            raise InvalidConfig(f"the policy's {name} {theirs} does not match the environment's {ours}")
    dims = env.action_space.shape[0]
    rng = np.random.default_rng(seed)
    rows = []
    for i in tqdm(range(episodes), desc="rl eval", unit="episode", disable=not progress):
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
    return {"episodes": rows, "inference_s": inference_time(model, obs), "step_time": step_time(params)}


def step_time(params: StanceEnvParams, steps: int = 300, seed: int = 0) -> float:
    """Median seconds per ``env.step`` with random actions (the params' own reward; resets excluded)."""
    env = RobustStanceEnv(params)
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


def summary(result: dict) -> dict:
    """Shares and counts of an evaluation: how often and by how much the policy beats nominal."""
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
