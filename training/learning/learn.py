"""``suf learn``: the mission's whole loop for one robot, resumable (``docs/DESIGN.md`` §7).

1. Datagen: random stances, and plans (torque, suf-exact) of the robot's tasks.
2. Train round 0 (an ensemble of ``members`` networks).
3. Round r ≥ 1: plan fresh task instances with round r−1's surrogate (chain feasible →
   torque → suf-surrogate, plus suf-exact from the same torque plan), label every knot
   exactly; this *measures* round r−1 (its error on its own plans, the realised exact
   SUF and its share of the exact planner's gain). Then fine-tune round r on all data.
4. Stop when a measured round's error on its own plans is ≤ ``error_tol`` and its share
   of the exact gain rose by less than ``rise_tol`` over the round before, at
   ``max_rounds``, or when the budget would be overrun by the next round (estimated
   from the last one). The measured round with the largest share is shipped; an
   unmeasured network never is, nor (unless asked) one that planned below torque on any
   of its own measured plans (:func:`choose_round`).

Every step writes its result into ``WORK/learn.json`` when it finishes; datasets resume
shard by shard. Re-running the same command continues from the last finished step.
"""

from __future__ import annotations

import contextlib
import json
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from tqdm import tqdm

from datagen.backends import check_backend, ray_session
from datagen.instances import InstanceSamplerConfig
from datagen.run import DatagenConfig, generate
from surrogate.errors import InvalidConfig
from training.learning.config import LearnConfig
from training.learning.rounds import measure_round, should_stop
from trajopt.model.robots import REGISTERED
from trajopt.transcription.tasks import TASKS

STATE_FILE = "learn.json"


def is_learn_work(path: Path) -> bool:
    """The only folders a run may work in: empty, or holding a ``suf learn`` run.

    That is ``learn.json``, or only the ``data`` of an interrupted first step.
    """
    path = Path(path)
    if not path.exists():
        return True
    if not path.is_dir():
        return False
    names = {p.name for p in path.iterdir()}
    return STATE_FILE in names or names <= {"data"}


ROUND_OBJECTIVES = ("torque", "suf-exact", "suf-surrogate")


def datagen_config(cfg: LearnConfig, source: str, samples: int, seed: int, objectives,
                   checkpoint=None) -> DatagenConfig:  # fmt: skip
    """The configuration of one of the run's datasets."""
    return DatagenConfig(robot=cfg.robot, source=source, samples=samples, seed=seed,
                         objectives=tuple(objectives), checkpoint=str(checkpoint) if checkpoint else None,
                         instances=InstanceSamplerConfig(tasks=cfg.tasks, knots=cfg.knots),
                         label=cfg.label, gradients=cfg.gradients, cone=cfg.cone)  # fmt: skip


def validate(cfg: LearnConfig, robot) -> None:
    """Refuse, before any work, a run that would fail later.

    Every dataset's configuration, the tasks on this robot and the cone target's base (the
    networks and optimiser settings are checked by :class:`LearnConfig` itself).
    """
    base = cfg.seed * 1000
    datagen_config(cfg, "stances", cfg.stances, base + 1, ("torque",))
    datagen_config(cfg, "plans", cfg.plans, base + 2, ("torque", "suf-exact"))
    datagen_config(cfg, "plans", cfg.round_plans, base + 100 + cfg.max_rounds, ROUND_OBJECTIVES, "round-0")
    if cfg.cone is not None and robot.spec.floating_base:
        raise InvalidConfig(f"--target cone: cone-volume labels are defined for fixed-base robots; "
                            f"{robot.name} has a floating base")  # fmt: skip
    names = InstanceSamplerConfig(tasks=cfg.tasks, knots=cfg.knots).task_names(robot)
    if not names:
        raise InvalidConfig(f"no registered task is written for {robot.name}'s base; name some with --tasks")
    for name in names:
        task = TASKS[name]
        written_for = REGISTERED.get(task.robot)
        if written_for is not None and written_for.floating_base != robot.spec.floating_base:
            raise InvalidConfig(f"--tasks: task {name} is written for {task.robot}, not for {robot.name}")
        feet = [foot for foot, _ in task.swing if foot not in robot.spec.contact_frames]
        if feet:
            raise InvalidConfig(f"--tasks: task {name} swings {feet}; {robot.name}'s contacts: "
                                f"{list(robot.spec.contact_frames)}")  # fmt: skip


@dataclass
class LearnRun:
    """Where a run is: its folders, its finished steps (``learn.json``) and its clock.

    ``backend`` ``ray``: every dataset (the round plans included) is built on one Ray cluster, ``ray``
    or else the one at ``address`` (default: a local one of ``workers`` CPUs) that :func:`learn` joins.
    """

    cfg: LearnConfig
    work: Path
    workers: int = 1
    budget_s: float = float("inf")
    progress: bool = True
    backend: str = "process"
    address: str | None = None
    steps: dict = field(default_factory=dict)
    started: float = field(default_factory=time.perf_counter)
    ray: object = field(default=None, repr=False)
    """A joined Ray cluster (:func:`datagen.backends.ray_session`); else :func:`learn` joins one."""

    def __post_init__(self) -> None:
        check_backend(self.backend, self.address)  # before the work folder is touched
        if self.ray is not None and self.backend != "ray":
            raise InvalidConfig(f"a joined Ray cluster was given to the {self.backend} backend")
        # absolute: the round datasets' configs name the checkpoint that planned them by path,
        # so the same work folder reached from another directory resumes
        self.work = Path(self.work).resolve()
        if not is_learn_work(self.work):
            raise InvalidConfig(f"--work {self.work} is not empty and holds no suf learn run ({STATE_FILE}); "
                                "choose a new or empty folder")  # fmt: skip
        self.work.mkdir(parents=True, exist_ok=True)
        path = self.work / STATE_FILE
        if path.exists():
            try:
                state = json.loads(path.read_text())
                config, steps = state.get("config"), state["steps"]
            except (ValueError, KeyError, TypeError, AttributeError) as exc:
                raise InvalidConfig(f"{path} is not a suf learn state file ({exc}); use a new --work "
                                    "folder") from exc  # fmt: skip
            if config != json_safe(self.cfg.as_dict()):
                raise InvalidConfig(
                    f"{self.work} holds a suf learn run with another configuration; use a new --work folder"
                )
            self.steps = steps
        else:
            self.save()  # the folder is now this run's (is_learn_work)

    def save(self) -> None:
        """Write ``learn.json`` atomically."""
        path = self.work / STATE_FILE
        tmp = path.with_suffix(".tmp")
        state = json_safe({"config": self.cfg.as_dict(), "steps": self.steps})
        tmp.write_text(json.dumps(state, indent=2, allow_nan=False) + "\n")
        tmp.replace(path)

    def elapsed(self) -> float:
        """Seconds since this invocation started (the budget is per invocation)."""
        return time.perf_counter() - self.started

    def data(self, name: str) -> Path:
        """Folder of the dataset ``name``."""
        return self.work / "data" / name

    def checkpoint(self, r: int) -> Path:
        """Folder of round ``r``'s checkpoint."""
        return self.work / f"round-{r}"

    def datagen(self, name: str, source: str, samples: int, seed: int, objectives, checkpoint=None) -> dict:
        """Build (or finish) one dataset; a finished step is not revisited."""
        if name in self.steps:
            return self.steps[name]
        start = time.perf_counter()
        dg = datagen_config(self.cfg, source, samples, seed, objectives, checkpoint)
        manifest = generate(dg, self.data(name), self.workers, self.backend, self.address,
                            progress=self.progress, ray=self.ray)  # fmt: skip
        self.steps[name] = {"rows": manifest["counts"]["rows"], "seconds": time.perf_counter() - start,
                            "plans": manifest["counts"]["plan_status"]}  # fmt: skip
        self.save()
        return self.steps[name]

    def train(self, r: int, datasets: list[str]) -> dict:
        """Train round 0, or fine-tune round ``r`` from round ``r − 1``, on ``datasets``."""
        name = f"train-{r}"
        if name in self.steps and (self.checkpoint(r) / "model.pt").exists():
            return self.steps[name]
        from training.learning.train import train_surrogate

        cfg = self.cfg
        start = time.perf_counter()
        _, meta = train_surrogate(
            [str(self.data(d)) for d in datasets], self.checkpoint(r), cfg.hidden, fit_cfg=cfg.fit_config(r),
            split_seed=cfg.seed, init=str(self.checkpoint(r - 1)) if r else None, progress=self.progress,
            target=cfg.target, members=cfg.members, plan_weight=cfg.plan_weight,
            planning={"kappa": cfg.kappa, "trust_weight": cfg.trust_weight}, concave=cfg.concave,
            overwrite=True,  # an unfinished step's round: the run's own folder, replaced whole
        )  # fmt: skip
        self.steps[name] = {"rows": sum(meta.training["rows"].values()), "datasets": list(datasets),
                            "test rmse": meta.metrics["test"]["rmse"],
                            "seconds": time.perf_counter() - start}  # fmt: skip
        self.save()
        return self.steps[name]


def json_safe(value):
    """``value`` with every non-finite float replaced by ``None`` (strict JSON has no NaN or ∞)."""
    if isinstance(value, dict):
        return {k: json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(v) for v in value]
    if isinstance(value, float) and not np.isfinite(value):
        return None
    return value


@contextlib.contextmanager
def joined(run: LearnRun):
    """On the ray backend, ``run.ray`` is a cluster for the block: the one given, or one joined here.

    One joined here is shut down when the block ends, also on an error or Ctrl-C.
    """
    if run.backend != "ray" or run.ray is not None:
        yield
        return
    with ray_session(run.workers, run.address) as ray:
        run.ray = ray
        try:
            yield
        finally:
            run.ray = None


def learn(run: LearnRun) -> list[dict]:
    """Run (or continue) the loop, on one Ray connection for the ray backend; a record per measured round."""
    with joined(run):
        return _loop(run)


def _loop(run: LearnRun) -> list[dict]:
    """:func:`learn`'s steps."""
    cfg = run.cfg
    base = cfg.seed * 1000
    steps = 3 + 2 * cfg.max_rounds
    bar = tqdm(total=steps, desc="learn", unit="step", disable=not run.progress)

    def step(what: str) -> None:
        bar.set_description(f"learn: {what}")

    step("stances")
    run.datagen("stances", "stances", cfg.stances, base + 1, ("torque",))
    bar.update()
    step("plans")
    run.datagen("plans", "plans", cfg.plans, base + 2, ("torque", "suf-exact"))
    bar.update()
    datasets = ["stances", "plans"]
    step("train round 0")
    run.train(0, datasets)
    bar.update()
    rounds: list[dict] = []
    for r in range(1, cfg.max_rounds + 1):
        name = f"round-{r}"
        step(f"plans with round {r - 1}")
        done = run.datagen(name, "plans", cfg.round_plans, base + 100 + r, ROUND_OBJECTIVES,
                           run.checkpoint(r - 1))  # fmt: skip
        bar.update()
        datasets.append(name)
        record = {"round": r - 1, "rows": run.steps[f"train-{r - 1}"]["rows"],
                  **measure_round(run.data(name), cfg.target)}  # fmt: skip
        rounds.append(record)
        err, share = record["mean abs(ρ̂−ρ) [N]"], record["share of exact gain"]
        bar.set_postfix(err=f"{err:.2f}", share=f"{share:.2f}")
        if should_stop(rounds, cfg) or r == cfg.max_rounds:
            break
        estimate = run.steps[f"train-{r - 1}"]["seconds"] + done["seconds"]  # the next round's length
        if f"train-{r}" not in run.steps and run.elapsed() + estimate > run.budget_s:
            run.steps["budget"] = {"stopped before round": r, "elapsed s": run.elapsed()}
            run.save()
            break
        step(f"fine-tune round {r}")
        run.train(r, datasets)
        bar.update()
    bar.close()
    run.steps["rounds"] = rounds
    run.save()
    return rounds
