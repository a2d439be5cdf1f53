"""The CasADi export of the surrogate against PyTorch (torch.func), at atol 1e-6."""

from pathlib import Path

import casadi as ca
import numpy as np
import pytest
import torch
from torch.func import grad, hessian

from surrogate.network.arrays import MLPConfig
from surrogate.network.casadi_export import mlp_function
from surrogate.network.torch_module import SufMLP, mlp_arrays


def make_model(activation, in_dim=7, seed=0):
    torch.manual_seed(seed)
    model = SufMLP(MLPConfig(in_dim, (16, 12), activation)).double()
    rng = np.random.default_rng(seed)
    model.set_normalisation(rng.normal(size=in_dim), rng.uniform(0.5, 2, in_dim), 45.0, 9.0)
    return model


@pytest.mark.parametrize("activation", ["silu", "tanh", "softplus"])
def test_values_gradients_hessians_match_torch(activation):
    model = make_model(activation)
    f = mlp_function(mlp_arrays(model))
    x = ca.SX.sym("x", 7)
    jac = ca.Function("g", [x], [ca.gradient(f(x), x)])
    hes = ca.Function("h", [x], [ca.hessian(f(x), x)[0]])
    scalar = lambda v: model(v)  # noqa: E731
    rng = np.random.default_rng(1)
    for _ in range(10):
        point = rng.normal(scale=3, size=7)
        xt = torch.tensor(point, dtype=torch.float64)
        np.testing.assert_allclose(float(f(point)), float(model(xt).detach()), atol=1e-6, rtol=0)
        np.testing.assert_allclose(
            np.array(jac(point)).ravel(), grad(scalar)(xt).detach().numpy(), atol=1e-6, rtol=0
        )
        np.testing.assert_allclose(
            np.array(hes(point)), hessian(scalar)(xt).detach().numpy(), atol=1e-6, rtol=0
        )


def test_batch_prediction_matches_torch():
    model = make_model("silu")
    X = np.random.default_rng(2).normal(size=(50, 7))
    with torch.no_grad():
        expected = model(torch.tensor(X)).numpy()
    batch = mlp_function(mlp_arrays(model)).map(X.shape[0])
    np.testing.assert_allclose(np.array(batch(X.T)).ravel(), expected, atol=1e-9)


def test_constant_features_are_not_divided_by_zero():
    model = make_model("tanh")
    model.set_normalisation(np.zeros(7), np.r_[np.zeros(1), np.ones(6)], 0.0, 1.0)
    assert float(model.x_std[0]) == 1.0


def test_rough_activation_is_rejected():
    with pytest.raises(ValueError, match="not smooth"):
        MLPConfig(3, (4,), "relu")


def _random_anymal_state(rng):
    from scipy.spatial.transform import Rotation

    q = np.r_[rng.normal(size=3), Rotation.random(random_state=1).as_quat(), rng.normal(size=18)]
    return q, rng.normal(size=18), rng.normal(size=12), np.array([1, 1, 0, 1]), np.tile([0, 0, 1.0], (4, 1))


def test_numpy_and_casadi_features_agree():
    from surrogate.features import FeatureSpec, features_casadi, features_numpy

    spec = FeatureSpec(18, 4, True)
    q, tau, lam, stance, normals = _random_anymal_state(np.random.default_rng(3))
    qs, ts, ls = ca.SX.sym("q", 25), ca.SX.sym("t", 18), ca.SX.sym("l", 12)
    f = ca.Function("feat", [qs, ts, ls], [features_casadi(spec, qs, ts, ls, stance, normals, 0.7)])
    expected = features_numpy(spec, q, tau, lam, stance, normals, 0.7)
    assert expected.size == spec.dim == len(spec.names())
    np.testing.assert_allclose(np.array(f(q, tau, lam)).ravel(), expected, atol=1e-12)
    ms, ns, mus = ca.SX.sym("m", 4), ca.SX.sym("n", 12), ca.SX.sym("mu")
    g = ca.Function("feat", [qs, ts, ls, ms, ns, mus], [features_casadi(spec, qs, ts, ls, ms, ns, mus)])
    symbolic = np.array(g(q, tau, lam, stance, normals.ravel(), 0.7)).ravel()
    np.testing.assert_allclose(symbolic, expected, atol=1e-12)


def test_features_ignore_translation_and_yaw_on_flat_ground():
    from scipy.spatial.transform import Rotation

    from surrogate.features import FeatureSpec, features_numpy

    spec = FeatureSpec(18, 4, True)
    q, tau, lam, stance, normals = _random_anymal_state(np.random.default_rng(4))
    yaw = Rotation.from_euler("z", 1.1)
    q2 = q.copy()
    q2[:3] = yaw.apply(q[:3]) + [0.5, -2.0, 0.0]
    q2[3:7] = (yaw * Rotation.from_quat(q[3:7])).as_quat()
    lam2 = yaw.apply(lam.reshape(4, 3)).ravel()
    a = features_numpy(spec, q, tau, lam, stance, normals, 0.7)
    b = features_numpy(spec, q2, tau, lam2, stance, normals, 0.7)
    np.testing.assert_allclose(a, b, atol=1e-12)


def _checkpoint(tmp_path):
    from surrogate.checkpoint import CheckpointMeta, save_checkpoint
    from surrogate.features import FeatureSpec

    model = SufMLP(MLPConfig(FeatureSpec(7, 0, False).dim, (16, 12), "silu")).double()
    meta = CheckpointMeta(
        robot="panda", urdf_sha256="ab" * 32, robot_spec={"name": "panda"}, features=FeatureSpec(7, 0, False),
        config=model.config, dataset_sha256="cd" * 32, metrics={"mae": 0.5, "n_test": 10},
    )  # fmt: skip
    return model, save_checkpoint(tmp_path / "ckpt", model, meta)


def test_checkpoint_round_trip_rebuilds_the_model(tmp_path):
    from surrogate.checkpoint import load_checkpoint

    model, folder = _checkpoint(tmp_path)
    loaded, meta = load_checkpoint(folder, robot="panda", urdf_sha256="ab" * 32)
    X = torch.randn(5, model.config.in_dim, dtype=torch.float64)
    with torch.no_grad():
        torch.testing.assert_close(loaded(X), model(X))
    assert meta.metrics["mae"] == 0.5 and "panda" in (folder / "card.md").read_text()


def test_checkpoint_mismatch_says_what_differs(tmp_path):
    from surrogate.checkpoint import CheckpointMismatch, load_checkpoint
    from surrogate.features import FeatureSpec

    _, folder = _checkpoint(tmp_path)
    with pytest.raises(CheckpointMismatch, match="robot is 'panda', expected 'anymal_kinova'.*URDF sha256"):
        load_checkpoint(folder, robot="anymal_kinova", urdf_sha256="00" * 32)
    with pytest.raises(CheckpointMismatch, match="features are"):
        load_checkpoint(folder, features=FeatureSpec(18, 4, True))


def test_corrupt_checkpoint_is_reported(tmp_path):
    from surrogate.checkpoint import CheckpointError, load_checkpoint

    _, folder = _checkpoint(tmp_path)
    (folder / "model.pt").write_bytes(b"not a checkpoint")
    with pytest.raises(CheckpointError, match="SHA-256 mismatch"):
        load_checkpoint(folder)
    with pytest.raises(CheckpointError, match="no checkpoint"):
        load_checkpoint(tmp_path / "missing")


def test_flipped_bytes_in_the_weights_are_refused(tmp_path):
    """Defect 1 of issue 12: 64 flipped bytes mid-file loaded silently and changed ρ̂ by 12 N."""
    from surrogate.checkpoint import CheckpointError, load_checkpoint

    _, folder = _checkpoint(tmp_path)
    data = bytearray((folder / "model.pt").read_bytes())
    mid = len(data) // 2
    data[mid : mid + 64] = bytes(b ^ 0xFF for b in data[mid : mid + 64])
    (folder / "model.pt").write_bytes(bytes(data))
    with pytest.raises(CheckpointError, match="SHA-256 mismatch"):
        load_checkpoint(folder)
    (folder / "manifest.json").unlink()
    with pytest.raises(CheckpointError, match="no manifest.json"):
        load_checkpoint(folder)


def test_shipped_checkpoints_verify_and_are_of_the_one_format():
    from surrogate.checkpoint import FORMAT, load_checkpoint

    for name in ("anymal_kinova", "panda", "anymal_kinova-true", "panda-true"):
        _, meta = load_checkpoint(Path("checkpoints") / name)
        assert meta.robot in name and meta.format == FORMAT


def test_a_format_1_checkpoint_is_refused_with_the_fix(tmp_path):
    from surrogate.checkpoint import CheckpointError, load_checkpoint, write_manifest

    _, folder = _checkpoint(tmp_path)
    payload = torch.load(folder / "model.pt", weights_only=True)
    payload = {"format": "robust-suf-surrogate/1", "state_dict": payload["state_dicts"][0],
               "meta": {**payload["meta"], "format": "robust-suf-surrogate/1"}}  # fmt: skip
    torch.save(payload, folder / "model.pt")
    write_manifest(folder)  # the hashes match: only the format is old
    with pytest.raises(CheckpointError, match="format 'robust-suf-surrogate/1'.*rebuild it with suf learn"):
        load_checkpoint(folder)


def test_a_folded_ensemble_predicts_the_members_mean():
    from surrogate.network.arrays import MLPArrays, MLPConfig, StackedEnsemble, mlp_numpy

    rng = np.random.default_rng(3)
    cfg = MLPConfig(in_dim=5, hidden=(7, 6), activation="silu")

    def member():
        shapes = [(7, 5), (6, 7), (1, 6)]
        weights, biases = [rng.normal(size=s) for s in shapes], [rng.normal(size=s[0]) for s in shapes]
        scale = (rng.normal(size=5), rng.uniform(0.5, 2, 5), float(rng.normal()), float(rng.uniform(1, 3)))
        return MLPArrays(cfg, weights, biases, *scale)

    members = [member() for _ in range(3)]
    folded = StackedEnsemble.of(members)
    X = rng.normal(size=(20, 5))
    expected = np.mean([mlp_numpy(m, X) for m in members], axis=0)
    np.testing.assert_allclose([folded.mean(x) for x in X], expected, rtol=1e-12, atol=1e-12)
    assert not np.allclose(expected, mlp_numpy(members[0], X))  # the members differ: the mean is a real test
