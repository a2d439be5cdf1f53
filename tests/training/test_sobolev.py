"""Sobolev training: gradient labels enter the loss and bring the network's directional
derivatives closer to the exact ones than a value-only fit of the same data."""

import numpy as np
import pytest

from datagen.run import DatagenConfig, generate
from surrogate.checkpoint import load_ensemble
from training.learning.config import FitConfig
from training.learning.data import load_training_data, split_by_instance
from training.learning.metrics import gradient_metrics
from training.learning.train import train_surrogate


@pytest.fixture(scope="module")
def gradient_data(tmp_path_factory):
    folder = tmp_path_factory.mktemp("grad") / "panda"
    generate(DatagenConfig("panda", "stances", 300, shard_size=150, gradients=2), folder, progress=False)
    return folder


def test_feature_directions_carry_the_label_direction(gradient_data):
    data = load_training_data([str(gradient_data)])
    assert data.grad_v.shape == (len(data.y), 2, data.X.shape[1])
    assert np.isfinite(data.grad_y).mean() > 0.95
    # panda's features start with q and τ: their directional derivative is the direction itself
    import pandas as pd

    df = pd.read_parquet(gradient_data / "data")
    df = df[df.status.isin(["solved", "almost_solved"])].reset_index(drop=True)
    u = np.asarray(df.grad_dirs[0]).reshape(2, -1)[0]
    np.testing.assert_allclose(data.grad_v[0, 0, :14], u[:14], atol=1e-6)


@pytest.mark.slow
def test_sobolev_fits_the_directional_derivatives_better(gradient_data, tmp_path):
    data = load_training_data([str(gradient_data)])
    train = split_by_instance(data.groups, 0).train
    errors = {}
    for w in (0.0, 1.0):
        cfg = FitConfig(epochs=80, batch=32, patience=80, sobolev=w)
        train_surrogate([str(gradient_data)], tmp_path / f"w{w}", (32, 32), fit_cfg=cfg, progress=False)
        models, meta, _ = load_ensemble(tmp_path / f"w{w}")
        errors[w] = gradient_metrics(models, data.X[train], data.grad_v[train], data.grad_y[train])["rmse"]
        assert meta.metrics["test gradients"]["directions"] > 0
    assert errors[1.0] < 0.5 * errors[0.0], errors
