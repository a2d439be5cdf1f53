"""The planning cost as an MX function with the weights as parameters: equal to PlanningCost.derivatives
for every activation, with and without spread and trust region; one function for every checkpoint of an
architecture; no callback (it compiles with gcc); a graph that does not grow with the widths; and the
knot cost through the features equal to the reduced cost."""

import shutil
import subprocess

import casadi as ca
import numpy as np
import pytest

from surrogate.errors import InvalidConfig
from surrogate.network.arrays import MLPArrays, MLPConfig
from surrogate.network.casadi_planning import (
    architecture_key,
    blas_link_flags,
    knot_cost_function,
    planning_function,
    planning_parameters,
)
from surrogate.planning import PlanningCost, fit_trust_region

N = 7


def _arrays(rng, hidden=(16, 12), activation="silu", n=N):
    widths = (n, *hidden, 1)
    weights = [rng.normal(size=(o, i)) / np.sqrt(i) for i, o in zip(widths[:-1], widths[1:])]
    biases = [rng.normal(size=W.shape[0]) for W in weights]
    return MLPArrays(MLPConfig(n, hidden, activation), weights, biases, rng.normal(size=n),
                     rng.uniform(0.5, 2, n), 40.0, 8.0)  # fmt: skip


def _cost(seed, activation="silu", kappa=0.8, trust=True, hidden=(16, 12), members=3):
    rng = np.random.default_rng(seed)
    train = rng.normal(size=(200, N)) @ rng.normal(size=(N, N))
    region = fit_trust_region(train, 0.5)
    arrays = tuple(_arrays(rng, hidden, activation) for _ in range(members))
    return PlanningCost(arrays, kappa, region, 1.5 if trust else 0.0), train, region


def _rows(train, region, rng):
    """Rows inside and outside the trust region and one far out (softplus's linear branch)."""
    inside = train[np.argsort(region.distance(train))[:2]]
    outside = train.mean(0) + 4 * train.std(0) * rng.normal(size=(2, N))
    return np.r_[inside, outside, 60 * rng.normal(size=(1, N))]


def _assert_equal(f, p, cost, X):
    d = cost.derivatives(X)
    for k, x in enumerate(X):
        value, gradient, hessian = (np.array(o) for o in f(x, p))
        assert value.item() == pytest.approx(d.value[k], rel=1e-10, abs=1e-10)
        np.testing.assert_allclose(gradient.ravel(), d.gradient[k], rtol=1e-10, atol=1e-11)
        np.testing.assert_allclose(hessian, d.hessian[k], rtol=1e-10, atol=1e-11)


@pytest.mark.parametrize("activation", ["silu", "tanh", "softplus"])
@pytest.mark.parametrize("kappa", [0.0, 0.8])
@pytest.mark.parametrize("trust", [False, True])
def test_value_gradient_hessian_equal_the_numpy_cost(activation, kappa, trust):
    cost, train, region = _cost(1, activation, kappa, trust)
    X = _rows(train, region, np.random.default_rng(2))
    if trust:
        excess = region.distance(X) - region.radius
        assert (excess > 0).sum() >= 2 and (excess < 0).sum() >= 2
    f = planning_function(cost)
    assert f.name() == "planning_cost" and f.name_in() == ["x", "p"]
    assert f.name_out() == ["value", "gradient", "hessian"] and f.sparsity_out(2).is_dense()
    _assert_equal(f, planning_parameters(cost), cost, X)
    first = planning_function(cost, hessian=False)
    assert first.n_out() == 2
    np.testing.assert_allclose(np.array(first(X[0], planning_parameters(cost))[1]).ravel(),
                               cost.derivatives(X[:1]).gradient[0], rtol=1e-12)  # fmt: skip


def test_one_function_serves_every_checkpoint_of_an_architecture():
    a, train, region = _cost(3)
    b, _, _ = _cost(4)
    X = _rows(train, region, np.random.default_rng(5))
    assert architecture_key(a) == architecture_key(b)
    f = planning_function(a)
    assert planning_function(b) is f
    assert not np.allclose(planning_parameters(a), planning_parameters(b))
    _assert_equal(f, planning_parameters(b), b, X)
    _assert_equal(f, planning_parameters(a), a, X)


def test_the_key_changes_with_the_structure_only():
    key = architecture_key(_cost(3)[0])
    others = [_cost(3, hidden=(16, 13))[0], _cost(3, activation="tanh")[0], _cost(3, kappa=0.0)[0],
              _cost(3, trust=False)[0], _cost(3, members=2)[0]]  # fmt: skip
    assert len({key, *(architecture_key(c) for c in others)}) == 6
    assert architecture_key(_cost(3, kappa=2.0)[0]) == key  # κ's value is a parameter


def test_the_graph_does_not_grow_with_the_width():
    narrow, wide = (planning_function(_cost(6, hidden=(w, w))[0]) for w in (16, 64))
    assert narrow is not wide
    assert narrow.n_instructions() == wide.n_instructions()
    assert wide.n_instructions() < 500 and wide.is_a("MXFunction")
    assert wide.size1_in(1) > 3 * narrow.size1_in(1)  # the weights are inputs, not constants


@pytest.mark.parametrize("blas", ["classic", "blasfeo"])
def test_the_blas_kernels_give_the_same_function(blas):
    cost, train, region = _cost(10, "tanh")
    f = planning_function(cost, blas=blas)
    assert f is not planning_function(cost) and f.n_instructions() == planning_function(cost).n_instructions()
    _assert_equal(f, planning_parameters(cost), cost, _rows(train, region, np.random.default_rng(11)))
    with pytest.raises(InvalidConfig, match="matrix-product kernel"):
        planning_function(cost, blas="mkl")


@pytest.mark.skipif(shutil.which("gcc") is None, reason="needs gcc")
@pytest.mark.parametrize("blas", ["reference", "classic"])
def test_the_function_compiles_to_c_and_loads_again(blas, tmp_path):
    cost, train, region = _cost(7, "softplus")
    f = planning_function(cost, blas=blas)
    source = tmp_path / "planning_cost.c"
    shutil.move(f.generate("planning_cost.c", {"with_header": False}), source)
    assert ("dgemm_" in source.read_text()) == (blas == "classic")
    library = tmp_path / "planning_cost.so"
    subprocess.run(["gcc", "-O1", "-shared", "-fPIC", "-o", str(library), str(source), "-lm",
                    *blas_link_flags(blas)], check=True)  # fmt: skip
    compiled = ca.external("planning_cost", str(library))
    X = _rows(train, region, np.random.default_rng(8))
    _assert_equal(compiled, planning_parameters(cost), cost, X)
    other = _cost(9, "softplus")[0]
    _assert_equal(compiled, planning_parameters(other), other, X)


def test_the_knot_cost_chains_like_the_reduced_cost(anymal, anymal_stances):
    from trajopt.model.contacts import AllContacts
    from trajopt.transcription.reduced_cost import ReducedCost
    from trajopt.transcription.surrogate_binding import load_surrogate

    surrogate = load_surrogate(anymal, "checkpoints/anymal_kinova").with_planning(kappa=0.7, trust_weight=0.4)
    states = anymal_stances[:3]
    full = [AllContacts.of_state(anymal.spec.contact_frames, s) for s in states]
    masks, normals, mu = np.array([c.mask for c in full], float), full[0].normals.ravel(), states[0].mu
    reduced = ReducedCost(surrogate, masks, normals, mu)
    Q, T = np.array([s.q for s in states]).T, np.array([s.tau for s in states]).T
    L = np.array([c.lam for c in full]).T
    V = np.r_[Q.T.ravel(), T.T.ravel(), L.T.ravel()]
    cost = surrogate.planning_cost
    f, p = knot_cost_function(cost, surrogate.feature_function()), planning_parameters(cost)
    blocks, gradient, total = reduced.hessian_blocks(V), reduced.gradient(V), 0.0
    for k in range(len(states)):
        c, g, H = f(Q[:, k], T[:, k], L[:, k], masks[k], normals, mu, p, 2.0)
        total += float(c) / 2  # c: DM 1×1
        np.testing.assert_allclose(np.array(g).ravel() / 2, gradient[reduced.blocks[k]], rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(np.array(ca.densify(H)) / 2, blocks[k], rtol=1e-9, atol=1e-9)
    assert total == pytest.approx(reduced.total(V), rel=1e-10)
