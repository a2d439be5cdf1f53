"""Networks concave in the torques and forces by construction (DESIGN §7.2).

Concavity is checked two ways: the Hessian's force block from CasADi's AD (never positive
eigenvalues), and the midpoint inequality of the PyTorch forward pass along random segments.
"""

import casadi as ca
import numpy as np
import pytest
import torch

from surrogate.errors import InvalidConfig
from surrogate.features import FeatureSpec
from surrogate.network.arrays import MLPConfig, weight_signs
from surrogate.network.casadi_export import mlp_function
from surrogate.network.torch_module import SufMLP, mlp_arrays
from tests.reference import sign_violation
from training.learning.config import FitConfig
from training.learning.fit import fit

SPEC = FeatureSpec(6, 2, False)
FORCES = list(SPEC.force_indices())
OTHERS = [i for i in range(SPEC.dim) if i not in FORCES]


def _config(context=8):
    return MLPConfig(SPEC.dim, (20, 16), "softplus", tuple(FORCES), context)


def _concave_target(X):
    """A function concave in the force features, not in the others: min of affine margins."""
    rng = np.random.default_rng(7)
    A = rng.normal(size=(5, len(FORCES)))
    shift = np.sin(X[:, OTHERS] @ rng.normal(size=len(OTHERS)))[:, None]
    margins = 3.0 + shift * rng.normal(size=5) - X[:, FORCES] @ A.T
    return -np.log(np.exp(-margins).sum(1)) + 2 * np.cos(X[:, OTHERS[0]])


def _trained(seed=0, epochs=60, sign=1.0):
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(600, SPEC.dim))
    y = sign * _concave_target(X)
    model = SufMLP(_config()).double()
    model.set_normalisation(X.mean(0), X.std(0), y.mean(), y.std())
    cfg = FitConfig(epochs=epochs, batch=64, lr=5e-3, patience=epochs, seed=seed)
    fit(model, X[:500], y[:500], X[500:], y[500:], cfg, progress=False)
    return model.eval(), X[500:], y[500:]


def _r2(model, X, y):
    with torch.no_grad():
        pred = model(torch.tensor(X)).numpy()
    return 1 - np.sum((pred - y) ** 2) / np.sum((y - y.mean()) ** 2)


def test_the_sign_pattern_cuts_the_forces_out_of_the_context_units():
    signs = weight_signs(_config())
    assert np.all(signs[0][:8][:, FORCES] == 0) and np.isnan(signs[0][:8][:, OTHERS]).all()
    assert np.isnan(signs[0][8:]).all()
    assert np.all(signs[1][:8, 8:] == 0) and np.all(signs[1][8:, 8:] == 1) and np.isnan(signs[1][:, :8]).all()
    assert np.all(signs[2][:, 8:] == -1) and np.isnan(signs[2][:, :8]).all()
    free = weight_signs(MLPConfig(SPEC.dim, (20, 16), "softplus"))
    assert all(np.isnan(s).all() for s in free)


def test_training_keeps_the_signs_and_fits_a_concave_target():
    model, X, y = _trained()
    assert sign_violation(model.config, mlp_arrays(model).weights) == 0.0
    convex, Xc, yc = _trained(sign=-1.0)  # the same data negated: convex in the forces
    fitted, refused = _r2(model, X, y), _r2(convex, Xc, yc)
    assert fitted > 0.75 and fitted > refused + 0.15, (fitted, refused)


def test_an_unprojected_step_would_break_the_signs():
    """Falsifiability: without :meth:`SufMLP.project` one Adam step leaves the sign pattern."""
    model = SufMLP(_config()).double()
    opt = torch.optim.Adam(model.parameters(), lr=1e-2)
    X = torch.randn(64, SPEC.dim, dtype=torch.float64)
    (model(X) ** 2).mean().backward()
    opt.step()
    assert sign_violation(model.config, mlp_arrays(model).weights) > 1e-4
    model.project()
    assert sign_violation(model.config, mlp_arrays(model).weights) == 0.0


def test_the_exported_network_is_concave_in_the_forces_only():
    model, X, _ = _trained()
    f = mlp_function(mlp_arrays(model))
    x = ca.SX.sym("x", SPEC.dim)
    hes = ca.Function("h", [x], [ca.hessian(f(x), x)[0]])
    force_top, other_top = [], []
    for point in X[:40] * 2.0:
        H = np.array(hes(point))
        force_top.append(np.linalg.eigvalsh(H[np.ix_(FORCES, FORCES)]).max())
        other_top.append(np.linalg.eigvalsh(H[np.ix_(OTHERS, OTHERS)]).max())
    assert max(force_top) <= 1e-9
    assert max(other_top) > 1e-3  # not concave everywhere: the other inputs are free


def test_midpoints_lie_above_their_chords_in_the_forces():
    model, X, _ = _trained(seed=1)
    rng = np.random.default_rng(5)
    a = torch.tensor(X[:100])
    b = a.clone()
    b[:, FORCES] += torch.tensor(rng.normal(scale=3.0, size=(100, len(FORCES))))
    with torch.no_grad():
        gap = model((a + b) / 2) - (model(a) + model(b)) / 2
        assert float(gap.min()) >= -1e-10
        c = a.clone()  # along the other inputs the inequality fails somewhere
        c[:, OTHERS] += torch.tensor(rng.normal(scale=3.0, size=(100, len(OTHERS))))
        assert float((model((a + c) / 2) - (model(a) + model(c)) / 2).min()) < -1e-3


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"activation": "silu"}, "needs softplus"),
        ({"context": 0}, "context"),
        ({"context": 16}, "context"),
        ({"concave_in": (0, 0)}, "distinct"),
        ({"concave_in": (99,)}, "distinct"),
        ({"concave_in": tuple(range(SPEC.dim))}, "other inputs"),
        ({"concave_in": ()}, "context units need"),
    ],
)
def test_bad_concave_configs_are_refused(kwargs, message):
    base = {"in_dim": SPEC.dim, "hidden": (20, 16), "activation": "softplus", "concave_in": tuple(FORCES),
            "context": 8}  # fmt: skip
    with pytest.raises(InvalidConfig, match=message):
        MLPConfig(**{**base, **kwargs})


def test_a_concave_checkpoint_round_trips_its_shape(tmp_path):
    from surrogate.checkpoint import CheckpointMeta, load_checkpoint, save_checkpoint

    model = SufMLP(_config()).double()
    meta = CheckpointMeta(robot="toy", urdf_sha256="ab" * 32, robot_spec={}, features=SPEC,
                          config=model.config, dataset_sha256="cd" * 32, metrics={})  # fmt: skip
    folder = save_checkpoint(tmp_path / "ckpt", model, meta)
    loaded, meta2 = load_checkpoint(folder)
    assert meta2.config == model.config and meta2.config.concave_in == tuple(FORCES)
    card = (folder / "card.md").read_text()
    assert "concave by construction in 12 inputs (tau0" in card and "lam1_z" in card
    assert sign_violation(meta2.config, mlp_arrays(loaded).weights) == 0.0


def test_the_shipped_concave_checkpoint_keeps_its_signs():
    from pathlib import Path

    from surrogate.checkpoint import load_checkpoint_arrays

    members, meta, _ = load_checkpoint_arrays(Path("checkpoints") / "anymal_kinova-concave", "anymal_kinova")
    assert meta.config.concave_in == FeatureSpec(18, 4, True).force_indices() and len(members) == 3
    assert meta.planning["kappa"] == 0.0
    assert all(sign_violation(meta.config, m.weights) == 0.0 for m in members)
