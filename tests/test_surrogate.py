"""The CasADi export of the surrogate against PyTorch (torch.func), at atol 1e-6."""

import ast
from pathlib import Path

import casadi as ca
import numpy as np
import pytest
import torch
from torch.func import grad, hessian

from surrogate.casadi_export import batch_predict, mlp_function
from surrogate.mlp import MLPConfig, SufMLP, mlp_arrays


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
    np.testing.assert_allclose(batch_predict(mlp_arrays(model), X), expected, atol=1e-9)


def test_constant_features_are_not_divided_by_zero():
    model = make_model("tanh")
    model.set_normalisation(np.zeros(7), np.r_[np.zeros(1), np.ones(6)], 0.0, 1.0)
    assert float(model.x_std[0]) == 1.0


def test_rough_activation_is_rejected():
    with pytest.raises(ValueError, match="not smooth"):
        MLPConfig(3, (4,), "relu")


def test_surrogate_does_not_import_trajopt():
    for path in Path("surrogate").glob("*.py"):
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            names = [a.name for a in node.names] if isinstance(node, ast.Import) else []
            if isinstance(node, ast.ImportFrom):
                names = [node.module or ""]
            assert not any(n.split(".")[0] == "trajopt" for n in names), path
