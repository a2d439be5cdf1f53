"""The planning cost (ensemble mean − κ·spread − trust-region penalty): its derivatives against
central differences and torch.func, its pieces against direct formulas, and the checkpoint's
members and trust region surviving a round trip."""

import numpy as np
import pytest
import torch

from surrogate.checkpoint import CheckpointMeta, load_ensemble, save_checkpoint
from surrogate.errors import CheckpointError, InvalidConfig
from surrogate.features import FeatureSpec
from surrogate.network.arrays import MLPConfig, mlp_numpy
from surrogate.network.torch_module import SufMLP, mlp_arrays
from surrogate.planning import PlanningCost, fit_trust_region


def _members(n_in, k, seed=0):
    out = []
    for i in range(k):
        torch.manual_seed(seed + i)
        model = SufMLP(MLPConfig(n_in, (12, 9), "silu")).double()
        model.set_normalisation(np.zeros(n_in), np.ones(n_in), 40.0, 8.0)
        out.append(model)
    return out


@pytest.fixture(scope="module")
def setting():
    rng = np.random.default_rng(4)
    n = 7
    models = _members(n, 3)
    train = rng.normal(size=(300, n)) @ rng.normal(size=(n, n))
    region = fit_trust_region(train, 0.6)
    # rows inside and well outside the region, so both branches of the penalty are checked
    inside = train[np.argsort(region.distance(train))[:3]]
    X = np.r_[inside, train.mean(0) + 4 * train.std(0) * rng.normal(size=(3, n))]
    return models, region, X


def test_value_is_the_formula(setting):
    models, region, X = setting
    cost = PlanningCost(tuple(mlp_arrays(m) for m in models), kappa=0.7, trust=region, trust_weight=2.0)
    values = np.array([mlp_numpy(mlp_arrays(m), X) for m in models])
    excess = np.maximum(region.distance(X) - region.radius, 0)
    expected = values.mean(0) - 0.7 * (np.sqrt(values.var(0) + 1.0) - 1.0) - 2.0 * excess**2
    np.testing.assert_allclose(cost.derivatives(X).value, expected, rtol=1e-12, atol=1e-10)
    assert (excess > 0).sum() >= 2 and (excess == 0).sum() >= 2
    np.testing.assert_allclose(cost.mean(X), values.mean(0), atol=1e-10)


def test_gradient_and_hessian_match_central_differences(setting):
    models, region, X = setting
    cost = PlanningCost(tuple(mlp_arrays(m) for m in models), kappa=1.3, trust=region, trust_weight=0.5)
    d = cost.derivatives(X)
    h = 1e-5
    for k in range(X.shape[0]):
        g = np.zeros(X.shape[1])
        H = np.zeros((X.shape[1],) * 2)
        for i in range(X.shape[1]):
            e = np.zeros(X.shape[1])
            e[i] = h
            up, down = cost.derivatives(X[k] + e, False), cost.derivatives(X[k] - e, False)
            g[i] = (up.value - down.value)[0] / (2 * h)
            H[i] = (cost.derivatives(X[k] + e).gradient - cost.derivatives(X[k] - e).gradient)[0] / (2 * h)
        np.testing.assert_allclose(d.gradient[k], g, rtol=1e-5, atol=1e-6)
        np.testing.assert_allclose(d.hessian[k], H, rtol=1e-4, atol=1e-5)


def test_ensemble_derivatives_match_torch_func(setting):
    models, _, X = setting
    cost = PlanningCost(tuple(mlp_arrays(m) for m in models), kappa=0.9)

    def c(x):
        ys = torch.stack([m(x) for m in models])
        return ys.mean() - 0.9 * (torch.sqrt(ys.var(unbiased=False) + 1.0) - 1.0)

    d = cost.derivatives(X)
    for k in range(X.shape[0]):
        x = torch.as_tensor(X[k])
        np.testing.assert_allclose(d.gradient[k], torch.func.grad(c)(x).detach().numpy(), atol=1e-9)
        np.testing.assert_allclose(d.hessian[k], torch.func.hessian(c)(x).detach().numpy(), atol=1e-8)


def test_settings_without_what_they_need_are_refused(setting):
    models, region, _ = setting
    one = (mlp_arrays(models[0]),)
    with pytest.raises(InvalidConfig, match="needs an ensemble"):
        PlanningCost(one, kappa=1.0)
    with pytest.raises(InvalidConfig, match="trust region"):
        PlanningCost(one, trust_weight=1.0)
    with pytest.raises(InvalidConfig, match=">= 0"):
        PlanningCost(one, trust=region, trust_weight=-1.0)


def test_checkpoint_keeps_members_trust_region_and_planning_defaults(setting, tmp_path):
    models, region, X = setting
    spec = FeatureSpec(7, 0, False)
    models = _members(spec.dim, 3, seed=10)
    meta = CheckpointMeta(robot="panda", urdf_sha256="ab" * 32, robot_spec={"name": "panda"}, features=spec,
                          config=models[0].config, dataset_sha256="cd" * 32, metrics={}, members=3,
                          planning={"kappa": 0.5, "trust_weight": 0.0},
                          rounds=[{"round": 0, "share of exact gain": 0.5}])  # fmt: skip
    trust = fit_trust_region(np.random.default_rng(0).normal(size=(50, spec.dim)))
    save_checkpoint(tmp_path / "ck", models, meta, trust)
    loaded, meta2, trust2 = load_ensemble(tmp_path / "ck")
    Z = torch.randn(4, spec.dim, dtype=torch.float64)
    with torch.no_grad():
        for a, b in zip(models, loaded):
            torch.testing.assert_close(a(Z), b(Z))
    assert meta2 == meta and trust2.radius == trust.radius
    np.testing.assert_array_equal(trust2.precision, trust.precision)
    card = (tmp_path / "ck" / "card.md").read_text()
    assert "3 member(s)" in card and "kappa 0.5" in card and "## Rounds" in card
    with pytest.raises(CheckpointError, match="meta.members"):
        save_checkpoint(tmp_path / "bad", models[:2], meta, trust)
