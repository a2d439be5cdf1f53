"""``suf train``: dataset folders → a self-describing checkpoint with test metrics and a parity plot."""

from __future__ import annotations

import sys
from dataclasses import asdict
from pathlib import Path

import numpy as np

from surrogate.checkpoint import TARGETS, CheckpointMeta, load_checkpoint, save_checkpoint
from surrogate.errors import InvalidConfig
from surrogate.network.arrays import MLPConfig
from surrogate.network.torch_module import SufMLP, predict
from training.config import FitConfig
from training.data import load_training_data, split_by_instance
from training.fit import fit
from training.metrics import metrics_by, parity_plot, regression_metrics


def train_surrogate(
    folders: list[str],
    out: str | Path,
    hidden: tuple[int, ...] = MLPConfig.__dataclass_fields__["hidden"].default,
    activation: str = MLPConfig.__dataclass_fields__["activation"].default,
    fit_cfg: FitConfig | None = None,
    split_seed: int = 0,
    init: str | None = None,
    progress: bool = True,
    target: str = "affine",
) -> tuple[SufMLP, CheckpointMeta]:
    """Train (or, with ``init``, fine-tune) a surrogate of ``target`` and write its checkpoint ``out``.

    Fine-tuning keeps the initial model's target: an ``affine`` model does not become a
    ``true`` one by ``--init`` (its normalisation was fitted to the other label).
    """
    fit_cfg = fit_cfg or FitConfig()
    data = load_training_data(folders, target)
    split = split_by_instance(data.groups, split_seed)
    if min(split.train.size, split.val.size, split.test.size) == 0:
        raise InvalidConfig(
            f"too few task instances ({np.unique(data.groups).size}) for a train/val/test split"
        )
    if init is not None:
        model, _ = load_checkpoint(init, data.robot, data.urdf_sha256, data.spec, target, data.robot_spec)
        model.train()
    else:
        model = SufMLP(MLPConfig(in_dim=data.spec.dim, hidden=tuple(hidden), activation=activation)).double()
        Xt, yt = data.X[split.train], data.y[split.train]
        model.set_normalisation(Xt.mean(0), Xt.std(0), yt.mean(), yt.std())
    history = fit(model, data.X[split.train], data.y[split.train], data.X[split.val], data.y[split.val],
                  fit_cfg, progress)  # fmt: skip
    model.eval()
    test, val = split.test, split.val
    pred_test = predict(model, data.X[test])
    metrics = {
        "test": regression_metrics(data.y[test], pred_test),
        "val": regression_metrics(data.y[val], predict(model, data.X[val])),
        "test by source": metrics_by(data.y[test], pred_test, data.sources[test]),
        "test by objective": metrics_by(data.y[test], pred_test, data.objectives[test]),
    }
    training = {
        "datasets": [str(f) for f in folders],
        "rows": {"train": int(split.train.size), "val": int(val.size), "test": int(test.size)},
        "instances": int(np.unique(data.groups).size),
        "target": f"{target}: {TARGETS[target]}",
        "dropped rows by label status": data.dropped,
        "split": f"by task instance, 80/10/10, seed {split_seed}",
        "fit": asdict(fit_cfg),
        "epochs run": len(history.train),
        "best epoch": history.best_epoch,
        "stopped early": history.stopped_early,
        "init": init,
        "command": " ".join(sys.argv),
    }
    meta = CheckpointMeta(
        robot=data.robot, urdf_sha256=data.urdf_sha256, robot_spec=data.robot_spec, features=data.spec,
        config=model.config, dataset_sha256=data.dataset_sha256, metrics=metrics, training=training,
        target=target,
    )  # fmt: skip
    save_checkpoint(out, model, meta)
    parity_plot(data.y[test], pred_test, data.sources[test], Path(out) / "parity.png",
                f"{data.robot} ({target}): test split, RMSE {metrics['test']['rmse']:.2f} N")  # fmt: skip
    return model, meta
