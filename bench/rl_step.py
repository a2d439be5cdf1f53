"""``suf rl bench``: the environment step's time by part, on seeded random rollouts (both rewards).

The rollout is timed alone first, as training steps it ('step'); then each step's parts are
timed again on the states it reached: the compiled IK (:mod:`training.rl_environment.ik`, from
the step's start), the arm's null space, the ρ_best network (folded into one network by
:class:`~surrogate.network.arrays.StackedEnsemble`) and the exact best-force SUF ρ_best (one
SOCP). ``step`` is the environment's whole ``step()``; a part a reward does not run is still
timed, for scale.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from bench.machine import run_conditions
from bench.report import write_report
from surrogate.network.arrays import StackedEnsemble
from training.rl_environment.env import RobustStanceEnv
from training.rl_environment.stance import (
    base_configuration,
    best_suf,
    ik_targets,
    predicted_best,
    resolve_checkpoint,
)
from trajopt.reports.tables import markdown_table
from trajopt.transcription.surrogate_binding import load_surrogate

PARTS = ("step", "IK", "null space", "network", "best-force SUF")


def _timed(fn, *args):
    start = time.perf_counter()
    out = fn(*args)
    return out, time.perf_counter() - start


def _error_stats(errors: list[float]) -> dict | None:
    """Mean |ρ̂ − ρ_best|, mean ρ̂ − ρ_best and their count on the visited states (None without any)."""
    if not errors:
        return None
    e = np.asarray(errors)
    return {"mean abs [N]": float(np.abs(e).mean()), "mean [N]": float(e.mean()),
            "p90 abs [N]": float(np.percentile(np.abs(e), 90)), "states": int(e.size)}  # fmt: skip


def _environments(best_checkpoint: str):
    yield "exact ρ_best reward", RobustStanceEnv()
    if resolve_checkpoint(best_checkpoint).exists():
        yield "ρ_best surrogate reward", RobustStanceEnv(reward="best-surrogate", checkpoint=best_checkpoint)


def bench_rl_step(
    steps: int = 200, seed: int = 0, best_checkpoint: str = "checkpoints/anymal_kinova-best"
) -> dict:
    """Median milliseconds of each part, per reward."""
    rows = []
    for label, env in _environments(best_checkpoint):
        rng = np.random.default_rng(seed)
        times = {p: [] for p in PARTS}
        errors: list[float] = []
        env.reset(seed=seed)
        network = env.surrogate or load_surrogate(env.robot, resolve_checkpoint(best_checkpoint))
        stacked = StackedEnsemble.of(network.members)
        visited = []  # first the rollout alone (as training steps it), then the parts on its states
        for k in range(steps):
            if k and k % env.params.episode_steps == 0:
                env.reset(seed=seed + k)
            prev = env.now
            _, dt = _timed(env.step, rng.uniform(-1, 1, env.action_space.shape[0]))
            times["step"].append(dt)
            visited.append((prev.q, env.now.offset, env.episode))
        for q_prev, offset, episode in visited:
            times["null space"].append(_timed(env.ik.arm_null_space, q_prev, 3)[1])
            q0 = base_configuration(episode, offset, q_prev)
            solved, dt = _timed(env.ik.solve, q0, ik_targets(episode))
            times["IK"].append(dt)
            exact, dt = _timed(best_suf, env.robot, solved.q, episode, env.best_solver)
            times["best-force SUF"].append(dt)
            predicted, dt = _timed(predicted_best, network, env.robot, solved.q, episode, stacked)
            times["network"].append(dt)
            if exact.ok:
                errors.append(predicted - exact.rho)
        rows.append({"environment": label, **{p: 1e3 * float(np.median(t)) for p, t in times.items()},
                     "network error": _error_stats(errors)})  # fmt: skip
    machine = run_conditions()
    return {"steps": steps, "seed": seed, "rows": rows, "machine": machine}


def write_bench_rl_step(result: dict, out: Path) -> str:
    """Write the Markdown table and its JSON; returns the Markdown."""
    header = ("environment", *(f"{p} [ms]" for p in PARTS))
    body = [(r["environment"], *(r[p] for p in PARTS)) for r in result["rows"]]
    text = (
        f"# Environment step by part (`suf rl bench`)\n\n{result['steps']} random steps per row (seed "
        f"{result['seed']}), medians, {result['machine']}. 'step' is the whole `env.step()` in a rollout "
        "timed alone, as training runs it; the parts are timed afterwards on the states it reached, one "
        "after another, so each pays for cold caches (the step's sum is less than theirs). 'null space' "
        "evaluates the gripper Jacobian too (a step reuses the IK's); 'network' is the ρ_best surrogate."
        "\n\n" + markdown_table(header, body) + "\n"
    )
    steps = {r["environment"]: r["step"] for r in result["rows"]}
    exact, learned = steps.get("exact ρ_best reward"), steps.get("ρ_best surrogate reward")
    if exact and learned:
        text += (f"\nStep: ρ_best surrogate reward {learned:.3f} ms, exact {exact:.3f} ms "
                 f"({exact / learned:.1f}×).\n")  # fmt: skip
    for r in result["rows"]:
        e = r.get("network error")
        if e:
            text += (f"\nThe ρ_best network on the {e['states']} states of '{r['environment']}': mean |ρ̂ − "
                     f"ρ_best| {e['mean abs [N]']:.2f} N (90th percentile {e['p90 abs [N]']:.2f} N), "
                     f"mean ρ̂ − ρ_best {e['mean [N]']:+.2f} N.\n")  # fmt: skip
    return write_report(out, None, text, result)
