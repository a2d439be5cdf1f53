"""Training and evaluating stable-baselines3 policies on ``suf/RobustStance-v1``.

A run folder holds ``model.zip``, ``run.json`` (the environment's params, the algorithm,
timesteps, seed, wall time, versions), ``monitor/*.monitor.csv`` (one per environment:
return, length and wall time of every episode), ``progress.csv`` and TensorBoard event files
(SB3's logger), ``learning_curve.png`` and ``card.md`` (with the evaluation once ``suf rl
eval`` ran). :func:`seed_curves` puts several runs on one step grid, mean ± std per algorithm.
"""

from __future__ import annotations

import dataclasses
import importlib.metadata
import json
import os
import sys
import time
import zipfile
from pathlib import Path

import numpy as np
from tqdm import tqdm

from surrogate.errors import CheckpointError, InvalidConfig, require
from surrogate.files import write_atomic
from surrogate.manifest import sha256_file
from training.rl_environment.stance import StanceEnvParams
from trajopt.reports.figures import save_figure

ALGOS = ("PPO", "SAC")
ENV_ID = "suf/RobustStance-v1"
"""The environment every run is trained on (:class:`~training.rl_environment.env.RobustStanceEnv`)."""


def _algo(name: str):
    import stable_baselines3 as sb3

    if name not in ALGOS:
        raise InvalidConfig(f"algo must be one of {ALGOS}, got {name!r}")
    return getattr(sb3, name)


def make_env(params: StanceEnvParams, monitor_file: str | None = None):
    """A monitored :class:`~training.rl_environment.env.RobustStanceEnv` (picklable, for vector envs)."""
    from stable_baselines3.common.monitor import Monitor

    from training.rl_environment.env import RobustStanceEnv

    def factory():
        return Monitor(RobustStanceEnv(params), monitor_file)

    return factory


def _progress_callback(total: int, disable: bool):
    from stable_baselines3.common.callbacks import BaseCallback

    class TqdmCallback(BaseCallback):
        def _on_training_start(self) -> None:
            self.bar = tqdm(total=total, unit="step", desc="rl train", disable=disable)

        def _on_step(self) -> bool:
            self.bar.update(self.training_env.num_envs)
            return True

        def _on_training_end(self) -> None:
            self.bar.close()

    return TqdmCallback()


MAX_ENVS = 64
"""Most vectorised environments (worker processes) one training starts."""


def check_training(params: StanceEnvParams, algo: str, timesteps: int, n_envs: int = 0) -> int:
    """Refuse a training that cannot work, before any worker starts; returns the number of environments.

    The params' checkpoint must fit the robot and the reward (one line, not a worker's traceback),
    and every environment must finish an episode (a learning curve needs one).
    """
    from training.rl_environment.env import robot_and_surrogate

    n_envs = n_envs or min(MAX_ENVS, max(1, os.cpu_count() or 1))
    require(1 <= n_envs <= MAX_ENVS, f"--envs must be 0 (all cores) to {MAX_ENVS}, got {n_envs}")
    _algo(algo)
    need = params.episode_steps * n_envs
    require(timesteps >= need, f"--timesteps must be >= {need} (one {params.episode_steps}-step episode for "
                               f"each of the {n_envs} environments), got {timesteps}")  # fmt: skip
    robot_and_surrogate(params)
    return n_envs


def train_policy(params: StanceEnvParams, out: str | Path, algo: str, timesteps: int, n_envs: int = 0,
                 seed: int = 0, progress: bool = True) -> dict:  # fmt: skip
    """Train ``timesteps`` steps of ``algo`` and save the policy; returns the run record (``run.json``)."""
    from stable_baselines3.common.logger import configure
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    n_envs = check_training(params, algo, timesteps, n_envs)
    out = Path(out)
    (out / "monitor").mkdir(parents=True, exist_ok=True)
    factories = [make_env(params, str(out / "monitor" / f"env{i}")) for i in range(n_envs)]
    venv = SubprocVecEnv(factories) if n_envs > 1 else DummyVecEnv(factories)
    venv.seed(seed)
    kwargs = (
        {"n_steps": max(64, 512 // n_envs), "batch_size": 64} if algo == "PPO" else {"learning_starts": 500}
    )
    model = _algo(algo)("MlpPolicy", venv, seed=seed, verbose=0, device="cpu", **kwargs)
    model.set_logger(configure(str(out), ["csv", "tensorboard"]))
    start = time.perf_counter()
    model.learn(total_timesteps=timesteps, callback=_progress_callback(timesteps, not progress))
    wall = time.perf_counter() - start
    venv.close()
    model.save(out / "model.zip")
    record = {
        "model_sha256": sha256_file(out / "model.zip"),
        "env_id": ENV_ID, "params": dataclasses.asdict(params), "algo": algo,
        "timesteps": timesteps, "n_envs": n_envs, "seed": seed, "algo_kwargs": kwargs, "wall_time": wall,
        "versions": {n: importlib.metadata.version(n) for n in ("stable-baselines3", "gymnasium", "torch")},
        "command": " ".join(sys.argv),
    }  # fmt: skip
    (out / "run.json").write_text(json.dumps(record, indent=2) + "\n")
    learning_curve_png(out, out / "learning_curve.png")
    write_card(out)
    return record


RUN_FILES = ("model.zip", "run.json", "progress.csv", "monitor", "learning_curve.png", "card.md", "eval.md",
             "eval.json")  # fmt: skip
"""What a run folder of ``suf rl train`` holds (and TensorBoard's ``events.out.tfevents.*``)."""


def is_run_folder(path: Path) -> bool:
    """``path`` is a run folder of ``suf rl train``: its files only, with ``run.json`` or ``model.zip``."""
    names = {p.name for p in Path(path).iterdir()} if Path(path).is_dir() else set()
    known = all(n in RUN_FILES or n.startswith("events.out.tfevents.") for n in names)
    return known and bool(names & {"run.json", "model.zip"})


def episodes(run: str | Path):
    """Every monitored episode of a run, in wall-time order: (wall time [s], return, length).

    :class:`CheckpointError` when the run has none (not a run folder, or no finished episode).
    """
    import pandas as pd

    files = sorted(Path(run, "monitor").glob("*.monitor.csv"))
    try:
        frames = [f for f in (pd.read_csv(f, skiprows=1) for f in files) if len(f)]
        df = pd.concat(frames).sort_values("t") if frames else None
        columns = () if df is None else (df.t.to_numpy(float), df.r.to_numpy(float), df.l.to_numpy(float))
    except (OSError, ValueError, KeyError, AttributeError) as exc:  # pandas' parser errors are ValueErrors
        raise CheckpointError(f"{run}: its monitor files cannot be read as episodes: {exc}") from exc
    if not columns:
        raise CheckpointError(f"{run} has no monitored episodes (monitor/*.monitor.csv): not a run "
                              "folder of suf rl train, or its training finished no episode")  # fmt: skip
    return columns


def smoothed(values: np.ndarray, window: int = 50) -> np.ndarray:
    """Trailing mean over ``window`` episodes."""
    c = np.cumsum(np.r_[0.0, values])
    k = np.arange(1, values.size + 1)
    lo = np.maximum(0, k - window)
    return (c[k] - c[lo]) / (k - lo)


def learning_curve_png(run: Path, path: Path) -> Path:
    """Episode return against environment steps and wall time: every episode, and their trailing mean."""
    from trajopt.reports.figures import legend_below, pyplot

    plt = pyplot()
    t, r, length = episodes(run)
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.9), dpi=130, sharey=True, layout="constrained")
    for ax, x, label in ((axes[0], np.cumsum(length), "environment steps"), (axes[1], t, "wall time [s]")):
        ax.plot(x, r, ".", ms=2, alpha=0.3, color="C0", label="return of each episode")
        ax.plot(x, smoothed(r), "-", color="C1", label="trailing mean over 50 episodes")
        ax.set_ylim(np.percentile(r, 2) - 0.1, r.max() + 0.1)
        ax.set_xlabel(label)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("episode return [1] (ΔSUF/scale − penalties)")
    fig.suptitle(f"{run.name}: learning curve (lowest 2 % of episodes off the scale)", fontsize=10)
    legend_below(fig, axes[:1], ncol=2, markerscale=4)
    fig.savefig(path)
    plt.close(fig)
    return path


def seed_curves(runs: list[str | Path], points: int = 60, window: int = 50) -> dict:
    """Smoothed episode return of each run on a common step grid, then mean and std per algorithm.

    Returns ``{algo: {"steps": grid, "mean": …, "std": …, "runs": n}}``; the grid ends at the
    shortest run of that algorithm.
    """
    by_algo: dict[str, list] = {}
    for run in runs:
        record = run_record(run)
        _, r, length = episodes(run)
        by_algo.setdefault(record["algo"], []).append((np.cumsum(length), smoothed(r, window)))
    out = {}
    for algo, curves in sorted(by_algo.items()):
        end = min(steps[-1] for steps, _ in curves)
        grid = np.linspace(min(steps[0] for steps, _ in curves), end, points)
        values = np.array([np.interp(grid, steps, ret) for steps, ret in curves])
        out[algo] = {"steps": grid, "mean": values.mean(0), "std": values.std(0), "runs": len(curves)}
    return out


def seed_curves_outputs(curves: dict, png: Path) -> tuple[Path, Path]:
    """The mean ± std curves as a PNG and a CSV beside it (``algo, steps, mean, std``)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 3.6), dpi=120)
    lines = ["algo,steps,mean,std"]
    for algo, c in curves.items():
        ax.plot(c["steps"], c["mean"], label=f"{algo} ({c['runs']} seeds)")
        ax.fill_between(c["steps"], c["mean"] - c["std"], c["mean"] + c["std"], alpha=0.25)
        lines += [f"{algo},{s:.0f},{m:.6g},{d:.6g}" for s, m, d in zip(c["steps"], c["mean"], c["std"])]
    ax.set_xlabel("environment steps")
    ax.set_ylabel("episode return (50-episode mean)")
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    png.parent.mkdir(parents=True, exist_ok=True)
    save_figure(fig, png)
    plt.close(fig)
    csv = png.with_suffix(".csv")
    write_atomic(csv, "\n".join(lines) + "\n")
    return png, csv


def run_record(run: str | Path) -> dict:
    """``run.json`` of a run folder; :class:`CheckpointError` if there is none or it is not a run record."""
    try:
        record = json.loads(Path(run, "run.json").read_text())
    except (OSError, ValueError) as exc:
        raise CheckpointError(f"{run} is not a run folder written by suf rl train (run.json: {exc})") from exc
    if not isinstance(record, dict) or record.get("algo") not in ALGOS:
        raise CheckpointError(f"{run}/run.json is not a run record of suf rl train (no algo of {ALGOS})")
    return record


def load_run(run: str | Path):
    """The policy and environment params of a run folder; :class:`CheckpointError` if it is not one."""
    run = Path(run)
    if not run.is_dir():
        raise CheckpointError(f"{run} is not a run folder written by suf rl train")
    try:
        record = json.loads((run / "run.json").read_text())
        env_id = record.get("env_id")
        raw = record["params"]
        params = StanceEnvParams(**{k: tuple(v) if isinstance(v, list) else v for k, v in raw.items()})
        algo = _algo(record["algo"])
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise CheckpointError(f"{run}/run.json cannot be read as a run record: {exc}") from exc
    if env_id != ENV_ID:
        raise CheckpointError(f"{run} is a run of {env_id!r}, not of {ENV_ID}, the only environment "
                              "(suf/RobustStance-v0 is retired): train it again")  # fmt: skip
    if not zipfile.is_zipfile(run / "model.zip"):
        raise CheckpointError(f"{run}/model.zip is missing or not a policy archive")
    expected = record.get("model_sha256")
    if expected is None:
        raise CheckpointError(f"{run}/run.json has no model_sha256: retrain, or add the archive's SHA-256")
    if sha256_file(run / "model.zip") != expected:
        raise CheckpointError(f"{run}/model.zip differs from run.json's model_sha256: the archive is corrupt")
    try:
        return algo.load(run / "model.zip", device="cpu"), params, record
    except Exception as exc:  # SB3 raises whatever the archive's parser hit
        raise CheckpointError(f"{run}/model.zip cannot be loaded as a policy: {exc}") from exc


def write_card(run: str | Path) -> Path:
    """``card.md`` of a run folder from ``run.json`` and, when present, ``eval.json``."""
    run = Path(run)
    record = json.loads((run / "run.json").read_text())
    p = record["params"]
    source = f"the surrogate {p['checkpoint']}" if p["reward"] == "best-surrogate" else "the exact solver"
    lines = [
        f"# {record['algo']} policy for `{record['env_id']}` ({p['robot']})\n",
        f"- reward: `{p['reward']}` (ρ_best from {source})",
        f"- timesteps: {record['timesteps']}, environments: {record['n_envs']}, seed {record['seed']}",
        f"- wall time: {record['wall_time']:.0f} s; versions: {record['versions']}",
        f"- algorithm options: `{record['algo_kwargs']}`; command: `{record['command']}`",
        f"- environment params: `{p}`",
        "",
        "![learning curve](learning_curve.png)",
    ]  # fmt: skip
    if (run / "eval.md").exists():
        lines += ["", "## Evaluation", "", (run / "eval.md").read_text().split("\n", 2)[2]]
    path, part = run / "card.md", run / ".card.md.part"
    part.write_text("\n".join(lines) + "\n")
    os.replace(part, path)  # never half written
    return path
