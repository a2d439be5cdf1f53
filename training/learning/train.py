"""``suf train``: dataset folders → a self-describing checkpoint with test metrics and a parity plot."""

from __future__ import annotations

import dataclasses
import sys
from dataclasses import asdict
from pathlib import Path

import numpy as np
import torch

from surrogate.card import TARGETS
from surrogate.checkpoint import CheckpointMeta, check_planning, load_ensemble, save_checkpoint
from surrogate.errors import InvalidConfig, SolverFailed
from surrogate.files import check_replaceable, exclusive, staged_folder
from surrogate.manifest import is_checkpoint_folder
from surrogate.network.arrays import MLPConfig
from surrogate.network.torch_module import SufMLP, predict
from surrogate.planning import fit_trust_region
from training.learning.config import FitConfig, check_network
from training.learning.data import load_training_data, split_by_instance
from training.learning.fit import fit
from training.learning.metrics import gradient_metrics, metrics_by, parity_plot, regression_metrics


def train_surrogate(
    folders: list[str],
    out: str | Path,
    hidden: tuple[int, ...] = MLPConfig.__dataclass_fields__["hidden"].default,
    activation: str | None = None,
    fit_cfg: FitConfig | None = None,
    split_seed: int = 0,
    init: str | None = None,
    progress: bool = True,
    target: str = "affine",
    members: int = 1,
    plan_weight: float = 1.0,
    planning: dict | None = None,
    trust_quantile: float = 0.99,
    concave: bool = False,
    overwrite: bool = False,
) -> tuple[list[SufMLP], CheckpointMeta]:
    """Train (or, with ``init``, fine-tune) a surrogate of ``target`` and write its checkpoint ``out``.

    ``out`` is locked for the whole run and checked first: it must be new, empty, or (with
    ``overwrite``) a checkpoint, which is then replaced whole once training has finished
    (:func:`surrogate.files.staged_folder`); an interrupted or failed run leaves it untouched.

    ``members`` networks are trained from seeds ``fit_cfg.seed + i`` (an ensemble,
    ``docs/DESIGN.md`` §7); rows of optimised plans weigh ``plan_weight`` in the loss; the
    trust region is fitted to the training split's features; ``planning`` holds the
    planner's defaults (``kappa``, ``trust_weight``). Fine-tuning keeps the initial model's
    target and member count: an ``affine`` model does not become a ``true`` one by ``--init``
    (its normalisation was fitted to the other label). ``concave``: networks concave in the
    torques and forces by construction (softplus only; DESIGN §7.2). ``activation``: None
    takes softplus for a concave network and the :class:`MLPConfig` default otherwise.
    """
    out = Path(out)
    with exclusive(out, "--out"):  # held from the check to the rename: no other writer in between
        check_replaceable(out, "checkpoint", is_checkpoint_folder, overwrite)
        models, meta, trust, parity, histories = _train(
            folders, hidden, activation, fit_cfg, split_seed, init, progress, target, members, plan_weight,
            planning, trust_quantile, concave)  # fmt: skip
        with staged_folder(out, "checkpoint", is_checkpoint_folder, overwrite) as stage:
            save_checkpoint(stage, models, meta, trust)
            write_loss_log(stage / TENSORBOARD, histories)
            y, pred, sources, title = parity
            parity_plot(y, pred, sources, stage / "parity.png", title)
    return models, meta


TENSORBOARD = "tensorboard"
"""Folder of a checkpoint holding the TensorBoard log of its training (``tensorboard --logdir``)."""


def write_loss_log(folder: Path, histories) -> None:
    """TensorBoard scalars ``loss/train``, ``loss/val`` per epoch of each member (one run per member)."""
    from torch.utils.tensorboard import SummaryWriter

    for i, h in enumerate(histories):
        with SummaryWriter(str(folder / f"member_{i}")) as writer:
            for epoch, (train, val) in enumerate(zip(h.train, h.val)):
                writer.add_scalar("loss/train", train, epoch)
                writer.add_scalar("loss/val", val, epoch)


def check_device(device: str) -> None:
    """:class:`InvalidConfig` unless ``device`` is ``cpu``, or ``cuda`` where torch sees a GPU."""
    if device not in ("cpu", "cuda"):
        raise InvalidConfig(f"--device must be cpu, cuda or auto, got {device!r}")
    if device == "cuda":
        import torch

        if not torch.cuda.is_available():
            raise InvalidConfig("--device cuda: torch sees no CUDA device on this machine; use --device cpu "
                                "or auto")  # fmt: skip


def _train(folders, hidden, activation, fit_cfg, split_seed, init, progress, target, members, plan_weight,
           planning, trust_quantile, concave):  # fmt: skip
    """Everything :func:`train_surrogate` does but write: models, meta, trust region, parity data, losses."""
    if activation is None:
        activation = "softplus" if concave else MLPConfig.__dataclass_fields__["activation"].default
    fit_cfg = fit_cfg or FitConfig()
    if plan_weight <= 0 or not np.isfinite(plan_weight):
        raise InvalidConfig(f"plan_weight must be finite and > 0, got {plan_weight}")
    check_network(tuple(hidden), members)
    if concave and min(hidden) < 2:
        raise InvalidConfig("a concave network needs every hidden layer at least 2 units wide")
    planning = dict(planning or {})
    check_planning(planning, members)
    check_device(fit_cfg.device)
    data = load_training_data(folders, target)
    split = split_by_instance(data.groups, split_seed)
    if min(split.train.size, split.val.size, split.test.size) == 0:
        raise InvalidConfig(
            f"too few task instances ({np.unique(data.groups).size}) for a train/val/test split"
        )
    if init is not None:
        models = _initial_models(init, data, target, members, concave)
    else:
        models = _new_models(data, split, hidden, activation, members, concave, fit_cfg.seed)
    histories = _fit_members(models, data, split, fit_cfg, plan_weight, progress)
    trust = fit_trust_region(data.X[split.train], trust_quantile)
    metrics, pred_test = _test_metrics(models, data, split)
    training = {
        "datasets": [str(f) for f in folders],
        "rows": {"train": int(split.train.size), "val": int(split.val.size), "test": int(split.test.size)},
        "instances": int(np.unique(data.groups).size),
        "target": f"{target}: {TARGETS[target]}",
        **({"cone": data.cone} if data.cone is not None else {}),
        "dropped rows by label status": data.dropped,
        "split": f"by task instance, 80/10/10, seed {split_seed}",
        "fit": asdict(fit_cfg),
        "members": f"{members}, seeds {fit_cfg.seed}…{fit_cfg.seed + members - 1}",
        "plan-row weight": plan_weight,
        "trust region": f"Mahalanobis, radius {trust.radius:.3g} (quantile {trust_quantile} of train rows)",
        "epochs run": [len(h.train) for h in histories],
        "best epoch": [h.best_epoch for h in histories],
        "stopped early": [h.stopped_early for h in histories],
        "init": init,
        "command": " ".join(sys.argv),
    }
    meta = CheckpointMeta(
        robot=data.robot, urdf_sha256=data.urdf_sha256, robot_spec=data.robot_spec, features=data.spec,
        config=models[-1].config, dataset_sha256=data.dataset_sha256, metrics=metrics, training=training,
        target=target, members=members, planning=planning,
    )  # fmt: skip
    title = f"{data.robot} ({target}): test split, RMSE {metrics['test']['rmse']:.2f} N"
    test = split.test
    return models, meta, trust, (data.y[test], pred_test, data.sources[test], title), histories


def _initial_models(init, data, target: str, members: int, concave: bool) -> list[SufMLP]:
    """The networks of the checkpoint ``init`` to fine-tune, checked to match ``members`` and ``concave``."""
    models, _, _ = load_ensemble(init, data.robot, data.urdf_sha256, data.spec, target, data.robot_spec)
    init_concave = bool(models[0].config.concave_in)
    if init_concave != concave:
        shape = "is concave in the forces" if init_concave else "is not concave in the forces"
        raise InvalidConfig(f"{init} {shape}: fine-tune it {'with' if init_concave else 'without'} "
                            "--concave")  # fmt: skip
    if len(models) != members:
        raise InvalidConfig(f"{init} has {len(models)} members, not {members}: fine-tune with --members "
                            f"{len(models)}")  # fmt: skip
    return models


def _new_models(data, split, hidden, activation: str, members: int, concave: bool,
                seed: int) -> list[SufMLP]:  # fmt: skip
    """``members`` fresh networks, normalised to the training split; member ``i`` drawn from ``seed + i``.

    The draws leave torch's global generator as it was: a run's networks never depend on what the
    process ran before.
    """
    Xt, yt = data.X[split.train], data.y[split.train]
    models = []
    for i in range(members):
        shape = {"concave_in": data.spec.force_indices(), "context": min(hidden) // 2} if concave else {}
        config = MLPConfig(in_dim=data.spec.dim, hidden=tuple(hidden), activation=activation, **shape)
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(seed + i)
            model = SufMLP(config).double()
        model.set_normalisation(Xt.mean(0), Xt.std(0), yt.mean(), yt.std())
        models.append(model)
    return models


def _fit_members(models, data, split, fit_cfg: FitConfig, plan_weight: float, progress: bool) -> list:
    """Fit each network from seed ``fit_cfg.seed + i``; plan rows weigh ``plan_weight``. Their histories."""
    weights = np.where(data.sources == "plans", plan_weight, 1.0)
    histories = []
    for i, model in enumerate(models):
        model.train()
        cfg_i = dataclasses.replace(fit_cfg, seed=fit_cfg.seed + i)
        grads = None if data.grad_v is None else (data.grad_v[split.train], data.grad_y[split.train])
        histories.append(fit(model, data.X[split.train], data.y[split.train], data.X[split.val],
                             data.y[split.val], cfg_i, progress, weights[split.train], weights[split.val],
                             desc=f"train {i + 1}/{len(models)}", gradients=grads))  # fmt: skip
        model.eval()
    return histories


def _test_metrics(models, data, split) -> tuple[dict, np.ndarray]:
    """The ensemble's metrics on the test and validation splits, and its test predictions."""
    test, val = split.test, split.val
    ensemble = lambda X: np.mean([predict(m, X) for m in models], axis=0)  # noqa: E731
    pred_test = ensemble(data.X[test])
    if not np.isfinite(ensemble(data.X)).all():
        raise SolverFailed("training diverged: the trained networks predict NaN or inf on some rows; "
                           "nothing was written: lower --lr or check the data")  # fmt: skip
    metrics = {
        "test": regression_metrics(data.y[test], pred_test),
        "val": regression_metrics(data.y[val], ensemble(data.X[val])),
        "test by source": metrics_by(data.y[test], pred_test, data.sources[test]),
        "test by objective": metrics_by(data.y[test], pred_test, data.objectives[test]),
    }
    if data.grad_v is not None:
        V, Y = data.grad_v[test], data.grad_y[test]
        metrics["test gradients"] = gradient_metrics(models, data.X[test], V, Y)
    return metrics, pred_test
