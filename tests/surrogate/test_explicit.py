"""The explicit NumPy derivatives of the network against torch.func, every activation and depth."""

import numpy as np
import pytest
import torch
from torch.func import grad, hessian

from surrogate.network.arrays import MLPConfig
from surrogate.network.explicit import mlp_derivatives
from surrogate.network.torch_module import SufMLP, mlp_arrays


@pytest.mark.parametrize("activation", ["silu", "tanh", "softplus"])
@pytest.mark.parametrize("hidden", [(16, 12), (10, 9, 8)])
def test_value_gradient_hessian_equal_torch(activation, hidden):
    torch.manual_seed(0)
    model = SufMLP(MLPConfig(7, hidden, activation)).double()
    rng = np.random.default_rng(1)
    model.set_normalisation(rng.normal(size=7), rng.uniform(0.5, 2, 7), 45.0, 9.0)
    X = rng.normal(scale=3, size=(6, 7))
    d = mlp_derivatives(mlp_arrays(model), X)
    for k, row in enumerate(X):
        xt = torch.tensor(row)
        with torch.no_grad():
            assert d.value[k] == pytest.approx(float(model(xt)), abs=1e-9)
        np.testing.assert_allclose(d.gradient[k], grad(model)(xt).detach().numpy(), atol=1e-9, rtol=0)
        np.testing.assert_allclose(d.hessian[k], hessian(model)(xt).detach().numpy(), atol=1e-9, rtol=0)
