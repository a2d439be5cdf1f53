"""``suf rl bench``: the environment step's time by part, on seeded random rollouts (v0 and v1).

Each step's parts are timed on the state the environment itself reaches: IK (DLS, base
fixed), the equilibrium QP (minimum-norm forces), the surrogate's SUF, the exact affine
SUF and the exact best-force SUF ρ_best. ``step`` is the environment's whole ``step()``.
"""

from __future__ import annotations

import json
import platform
import time
from pathlib import Path

import numpy as np

from training.rl.env import RobustStanceEnv, RobustStanceV1
from training.rl.stance import base_configuration, best_suf, exact_suf, predicted_suf, solve_ik, stance_state
from trajopt.reports.tables import markdown_table

PARTS = ("step", "IK", "equilibrium", "surrogate SUF", "exact SUF", "best-force SUF")


def _timed(fn, *args):
    start = time.perf_counter()
    out = fn(*args)
    return out, time.perf_counter() - start


def bench_rl_step(steps: int = 200, seed: int = 0) -> dict:
    """Median milliseconds of each part, per environment version and reward."""
    rows = []
    envs = (("v0, surrogate reward", RobustStanceEnv()),
            ("v0, exact reward", RobustStanceEnv(reward="exact")),
            ("v1, best-force reward", RobustStanceV1()))  # fmt: skip
    for label, env in envs:
        rng = np.random.default_rng(seed)
        times = {p: [] for p in PARTS}
        env.reset(seed=seed)
        for k in range(steps):
            if k and k % env.params.episode_steps == 0:
                env.reset(seed=seed + k)
            prev = env.now
            _, dt = _timed(env.step, rng.uniform(-1, 1, env.action_space.shape[0]))
            times["step"].append(dt)
            q0 = base_configuration(env.episode, env.now.offset, prev.q)
            (q, _), dt = _timed(solve_ik, env.robot, env._data, q0, env.episode, env.params.ik_iterations)
            times["IK"].append(dt)
            state, dt = _timed(stance_state, env.robot, q, env.episode)
            times["equilibrium"].append(dt)
            if state is None:
                continue
            times["surrogate SUF"].append(_timed(predicted_suf, env.surrogate, env.robot, state)[1])
            times["exact SUF"].append(_timed(exact_suf, env.solver, state)[1])
            times["best-force SUF"].append(_timed(best_suf, env.robot, state)[1])
        rows.append({"environment": label, **{p: 1e3 * float(np.median(t)) for p, t in times.items()}})
    machine = f"{platform.processor() or platform.machine()}, Python {platform.python_version()}, one thread"
    return {"steps": steps, "seed": seed, "rows": rows, "machine": machine}


def write_bench_rl_step(result: dict, out: Path) -> str:
    """Write the Markdown table and its JSON; returns the Markdown."""
    header = ("environment", *(f"{p} [ms]" for p in PARTS))
    body = [(r["environment"], *(r[p] for p in PARTS)) for r in result["rows"]]
    text = (
        f"# Environment step by part (`suf rl bench`)\n\n{result['steps']} random steps per row (seed "
        f"{result['seed']}), medians, {result['machine']}. 'step' is the whole `env.step()`; the parts are "
        "timed again on the state it reached.\n\n" + markdown_table(header, body) + "\n"
    )
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text)
    out.with_suffix(".json").write_text(json.dumps(result, indent=2) + "\n")
    return text
