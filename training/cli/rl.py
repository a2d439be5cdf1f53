"""``suf rl train``, ``suf rl eval``, ``suf rl curves`` and ``suf rl bench`` on ``suf/RobustStance-v1``."""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

import numpy as np

from surrogate.errors import InvalidConfig
from surrogate.files import exclusive
from training.cli.common import bounded_int, nonnegative_int, positive_int, seed_int, writable_folder
from training.cli.outputs import add_out_file, guarded
from training.cli.threads import add_threads_argument
from trajopt.reports.tables import markdown_table

TIMESTEPS = 20_000
"""Default training budget of ``suf rl train`` [environment steps]."""
RUN_KIND = "run of suf rl train"
"""What a run folder holds, in messages."""
EVAL_FILES = ("eval.md", "eval.json")
"""What ``suf rl eval`` writes (and the run's ``card.md`` when it evaluates into the run folder)."""


def png_path(text: str) -> Path:
    """An argparse ``type``: a file name ending in ``.png`` (what is written is what is printed)."""
    if Path(text).suffix.lower() != ".png" or not Path(text).stem:
        raise argparse.ArgumentTypeError(f"must be a .png file name, got {text!r}")
    return Path(text)


def cmd_rl_train(args: argparse.Namespace) -> int:
    """Train a policy on suf/RobustStance-v1 and write the run folder."""
    from surrogate.files import check_replaceable, refuse_inside_output, staged_folder
    from training.rl_agents.agents import ENV_ID, check_training, is_run_folder, train_policy
    from training.rl_environment.stance import StanceEnvParams

    own = {"checkpoint": args.checkpoint} if args.checkpoint else {}
    params = StanceEnvParams(reward=args.reward, **own)
    if args.checkpoint and params.reward == "best":
        raise InvalidConfig("--checkpoint is not used by the exact 'best' reward (the policy observes no "
                            "network); drop it, or use --reward best-surrogate")  # fmt: skip
    out = Path(args.out)
    refuse_inside_output(out)
    check_replaceable(out, RUN_KIND, is_run_folder, args.overwrite)  # before any work
    check_training(params, args.algo, args.timesteps, args.envs)
    with staged_folder(out, RUN_KIND, is_run_folder, overwrite=args.overwrite) as staging:
        record = train_policy(params, staging, args.algo, args.timesteps, args.envs, args.seed,
                              not args.quiet)  # fmt: skip
    print(f"{record['algo']} on {ENV_ID} ({params.reward} reward): {record['timesteps']} steps, "
          f"{record['n_envs']} envs, {record['wall_time']:.0f} s")  # fmt: skip
    print(f"written: {args.out}/model.zip, run.json, progress.csv, monitor/, learning_curve.png")
    return 0


def cmd_rl_eval(args: argparse.Namespace) -> int:
    """Evaluate a run on seeded episodes; write eval.md and eval.json into the run folder (or --out).

    The folder is locked for the whole evaluation: a second evaluation into it is refused at once.
    """
    with exclusive(args.out or args.model, "--out" if args.out else "the run folder"):
        return _rl_eval(args, _check_eval_out(args))


def _rl_eval(args: argparse.Namespace, out: Path) -> int:
    """Exact final ρ_best of the policy against nominal, random, search and optimiser; eval.md and .json."""
    from training.rl_agents.agents import load_run
    from training.rl_agents.evaluate import evaluate, summary

    model, params, record = load_run(args.model)
    result = evaluate(model, params, args.episodes, args.seed, args.search_samples,
                      args.optimiser_evaluations, not args.quiet)  # fmt: skip
    result["run"] = record
    result["summary"] = total = summary(result)
    rows = result["episodes"]
    keys = ("policy", "nominal", "random", "best random posture", "optimiser")
    table = [(k, len(rows), float(np.mean([r[k] for r in rows])), float(np.median([r[k] for r in rows])),
              float(np.min([r[k] for r in rows]))) for k in keys]  # fmt: skip
    text = f"# `suf rl eval {args.model}`: {args.episodes} seeded episodes from seed {args.seed}\n\n"
    text += ("Exact final ρ_best [N] (DESIGN §3.5) of each episode's last configuration. 'best random "
             f"posture': the best of {args.search_samples} uniform postures (base offset and arm null "
             "space, training/rl_environment/posture.py); 'optimiser': Powell's method on the same 9 posture "
             f"variables, at most {args.optimiser_evaluations} exact solves per episode.\n\n")  # fmt: skip
    text += markdown_table(("controller", "episodes", "mean [N]", "median [N]", "min [N]"), table)
    n = total["episodes"]
    text += (f"\n\n- policy beats nominal on {total['policy beats nominal']}/{n} episodes; "
             f"policy − nominal mean {total['policy gain mean [N]']:+.2f} N, optimiser − nominal "
             f"{total['optimiser gain mean [N]']:+.2f} N: {100 * total['share of optimiser gain']:.0f} % "
             "of the optimiser's gain\n")  # fmt: skip
    text += f"- policy ≥ best random posture on {total['policy ≥ best random posture']}/{n} episodes\n"
    text += (f"- inference {1e3 * result['inference_s']:.3f} ms per decision (median); the optimiser "
             f"{total['optimiser seconds mean']:.2f} s per episode (mean); env step "
             f"{1e3 * result['step_time']:.2f} ms with the policy's reward ({params.reward})\n")  # fmt: skip
    return _write_eval(args, out, text, result)


def _check_eval_out(args: argparse.Namespace) -> Path:
    """Where ``suf rl eval`` writes, checked before any work: writable, no evaluation replaced by default."""
    out = Path(args.out or args.model)
    what = "--out" if args.out else "the run folder"
    if out.is_dir() or args.out:  # a missing run folder is load_run's error
        writable_folder(out, what)
    if args.out:
        _check_eval_folder(out, Path(args.model))
    held = [name for name in EVAL_FILES if (out / name).exists()]
    if held and not args.overwrite:
        raise InvalidConfig(f"{what} {out} already holds an evaluation ({', '.join(held)}); pass --overwrite "
                            "to replace it")  # fmt: skip
    return out


def _check_eval_folder(out: Path, run: Path) -> None:
    """An --out other than the run folder: new, empty or an evaluation's folder, outside any output."""
    from surrogate.files import is_lock_file, refuse_inside_output

    if out.is_dir() and run.is_dir() and out.resolve() == run.resolve():
        return
    refuse_inside_output(out)
    names = {p.name for p in out.iterdir() if not is_lock_file(p)} if out.is_dir() else set()
    if not names <= set(EVAL_FILES):
        held = ", ".join(sorted(names))[:200]
        raise InvalidConfig(f"--out {out} holds other files than an evaluation ({held}); "
                            "choose a new or empty folder")  # fmt: skip


def _replace_text(path: Path, text: str) -> None:
    """Write ``path`` through a temporary sibling, so that it is never half written."""
    part = path.with_name(f".{path.name}.part")
    part.write_text(text)
    os.replace(part, path)


def _write_eval(args: argparse.Namespace, out: Path, text: str, result: dict) -> int:
    """Write eval.md, eval.json (and the run's card) into ``out``; print the report."""
    from training.rl_agents.agents import write_card

    out.mkdir(parents=True, exist_ok=True)
    _replace_text(out / "eval.json", json.dumps(result, indent=2, default=float) + "\n")
    _replace_text(out / "eval.md", text)
    if out.resolve() == Path(args.model).resolve():
        write_card(out)
    print(text)
    print(f"written: {out}/eval.md and eval.json")
    return 0


def cmd_rl_curves(args: argparse.Namespace) -> int:
    """Mean ± std learning curves across seeds, per algorithm: a PNG and its CSV."""
    from training.rl_agents.agents import seed_curves, seed_curves_outputs

    seen: dict[Path, str] = {}
    for run in args.runs:  # one run given twice would count as two seeds
        key = Path(run).resolve()
        if key in seen:
            raise InvalidConfig(f"run folder {run} is given twice (also as {seen[key]}): a run is one seed")
        seen[key] = run
    png, csv = seed_curves_outputs(seed_curves(args.runs), args.out)
    print(f"written: {png} and {csv}")
    return 0


def cmd_rl_bench(args: argparse.Namespace) -> int:
    """Time the environment step by part and write a Markdown table."""
    from bench.rl_step import bench_rl_step, write_bench_rl_step

    out = Path(args.out)
    print(write_bench_rl_step(bench_rl_step(args.steps, args.seed), out))
    print(f"written: {out} and {out.with_suffix('.json')}")
    return 0


def register(sub, bench_sub) -> None:
    """Add ``suf rl``."""
    rl = sub.add_parser("rl", help="reinforcement learning: the RL environment (suf/RobustStance-v1), SB3")
    rl_sub = rl.add_subparsers(dest="rl", required=True)
    p = rl_sub.add_parser("train", help="train a policy")
    p.add_argument("--algo", choices=("PPO", "SAC"), default="PPO", help="stable-baselines3 algorithm")
    p.add_argument("--timesteps", type=positive_int, default=TIMESTEPS, help="environment steps to train for")
    p.add_argument("--reward", choices=("best", "best-surrogate"), default="best",
                   help="best: the exact ρ_best; best-surrogate: the ρ_best network of "
                   "--checkpoint")  # fmt: skip
    p.add_argument("--checkpoint", help="ρ_best surrogate of --reward best-surrogate "
                   "(default: checkpoints/anymal_kinova-best)")  # fmt: skip
    p.add_argument(
        "--envs",
        type=bounded_int(0, 64),
        default=0,
        help="vectorised environments, <= 64 (0: all cores)",
    )
    p.add_argument("--seed", type=seed_int, default=0, help="training seed")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--out", required=True, help="run folder (written whole when training is done)")
    p.add_argument("--overwrite", action="store_true", help="replace a run already in --out, whole")
    add_threads_argument(p)
    p.set_defaults(func=cmd_rl_train, outputs={"out": "folder"})
    p = rl_sub.add_parser("eval", help="evaluate a trained policy by the exact final ρ_best")
    p.add_argument("model", help="run folder written by suf rl train")
    p.add_argument("--episodes", type=positive_int, default=100, help="seeded evaluation episodes")
    p.add_argument(
        "--seed", type=seed_int, default=10_000, help="first evaluation seed (training uses others)"
    )
    p.add_argument("--search-samples", type=nonnegative_int, default=100,
                   help="baseline: best exact ρ_best of N random postures per episode")  # fmt: skip
    p.add_argument("--optimiser-evaluations", type=positive_int, default=600,
                   help="baseline: exact ρ_best solves of the per-episode posture optimiser")  # fmt: skip
    p.add_argument("--out", help="default: the run folder")
    p.add_argument("--overwrite", action="store_true", help="replace an evaluation already there")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_rl_eval, outputs={"out": "folder"})
    p = rl_sub.add_parser("curves", help="learning curves of several runs: mean ± std across seeds")
    p.add_argument("runs", nargs="+", help="run folders written by suf rl train")
    p.add_argument("--out", type=png_path, default="bench/rl_curves.png", help="PNG file (its CSV beside it)")
    p.add_argument("--overwrite", action="store_true", help="replace the output files if they exist")
    p.set_defaults(func=guarded(cmd_rl_curves, (".csv",)), outputs={"out": "file"})
    p = rl_sub.add_parser("bench", help="the environment step's time by part (both rewards)")
    p.add_argument("--steps", type=positive_int, default=200, help="random steps per environment")
    p.add_argument("--seed", type=seed_int, default=0, help="rollout seed")
    add_out_file(p, "bench/rl_step.md", "Markdown table (its JSON beside it)")
    p.set_defaults(func=guarded(cmd_rl_bench), outputs={"out": "file"})
