"""The reduced-space learned cost: value, gradient and Hessian against torch.func and CasADi's AD,
equal to the lifted form at consistent points, and a solve."""

import casadi as ca
import numpy as np
import pytest
import torch
from torch.func import grad, hessian

from surrogate.checkpoint import CheckpointMeta, save_checkpoint
from surrogate.network.arrays import MLPConfig
from surrogate.network.torch_module import SufMLP
from trajopt.transcription.chain import plan
from trajopt.transcription.initial_guess import cold_start
from trajopt.transcription.objectives.configured import ConfiguredObjective
from trajopt.transcription.problem import build_problem
from trajopt.transcription.reduced_cost import ReducedCost
from trajopt.transcription.surrogate_binding import feature_spec, load_surrogate
from trajopt.transcription.tasks import get_task


def _panda_checkpoint(panda, folder, hidden, activation, seed=0):
    torch.manual_seed(seed)
    spec = feature_spec(panda)
    model = SufMLP(MLPConfig(spec.dim, hidden, activation)).double()
    rng = np.random.default_rng(seed)
    model.set_normalisation(rng.normal(size=spec.dim), rng.uniform(0.5, 2, spec.dim), 45.0, 9.0)
    meta = CheckpointMeta(
        robot="panda",
        urdf_sha256=panda.urdf_sha256,
        robot_spec=panda.spec.as_dict(),
        features=spec,
        config=model.config,
        dataset_sha256="0" * 64,
        metrics={},
    )
    save_checkpoint(folder, model, meta)
    return model, load_surrogate(panda, folder)


@pytest.mark.parametrize("activation", ["silu", "tanh", "softplus"])
@pytest.mark.parametrize("hidden", [(16, 12), (10, 9, 8)])
def test_the_whole_cost_equals_torch(activation, hidden, panda, tmp_path):
    model, surrogate = _panda_checkpoint(panda, tmp_path / "ck", hidden, activation)
    K, mu = 4, 0.7
    cost = ReducedCost(surrogate, np.zeros((K, 0)), np.zeros(0), mu)
    rng = np.random.default_rng(2)
    Q, T = rng.normal(size=(7, K)), rng.normal(scale=5, size=(7, K))
    V = np.r_[Q.T.ravel(), T.T.ravel()]  # vec Q, vec T (column per knot); no forces on a fixed base

    def knot(v):  # the panda's features: q, τ, gravity in the base frame, μ
        return model(torch.cat([v, torch.tensor([0.0, 0.0, -1.0, mu], dtype=torch.float64)]))

    blocks = cost.hessian_blocks(V)
    total, gradient = 0.0, np.zeros(V.size)
    for k in range(K):
        v = torch.tensor(np.r_[Q[:, k], T[:, k]])
        with torch.no_grad():
            total += float(knot(v))
        g = grad(knot)(v).detach().numpy()
        gradient[[*range(7 * k, 7 * k + 7), *range(7 * K + 7 * k, 7 * K + 7 * k + 7)]] = g
        np.testing.assert_allclose(blocks[k], hessian(knot)(v).detach().numpy(), atol=1e-8, rtol=0)
    assert cost.total(V) == pytest.approx(total, abs=1e-8)
    np.testing.assert_allclose(cost.gradient(V), gradient, atol=1e-8, rtol=0)


@pytest.mark.slow
def test_the_quadruped_cost_equals_casadi_ad(anymal, anymal_stances):
    surrogate = load_surrogate(anymal, "checkpoints/anymal_kinova").with_planning(kappa=0, members=1)
    from trajopt.model.contacts import AllContacts

    states = anymal_stances[:3]  # random stances, some with a lifted foot: in the network's domain
    frames = anymal.spec.contact_frames
    full = [AllContacts.of_state(frames, s) for s in states]
    masks = np.array([f.mask for f in full], float)
    normals = full[0].normals.ravel()
    mu = states[0].mu
    K = len(states)
    cost = ReducedCost(surrogate, masks, normals, mu)
    Q = np.array([s.q for s in states]).T
    T = np.array([s.tau for s in states]).T
    L = np.array([f.lam for f in full]).T
    V = np.r_[Q.T.ravel(), T.T.ravel(), L.T.ravel()]
    f = surrogate.knot_function()  # nested SX network, itself tested against torch.func
    v = ca.SX.sym("v", 25 + 18 + 12)
    blocks = cost.hessian_blocks(V)
    values = []
    for k in range(K):
        rho = f(v[:25], v[25:43], v[43:], masks[k], normals, mu)
        point = np.r_[Q[:, k], T[:, k], L[:, k]]
        H = np.array(ca.Function("h", [v], [ca.hessian(rho, v)[0]])(point))
        np.testing.assert_allclose(blocks[k], H, atol=1e-7, rtol=1e-6)
        values.append(float(f(Q[:, k], T[:, k], L[:, k], masks[k], normals, mu)))
    assert cost.total(V) == pytest.approx(sum(values), abs=1e-9)


def test_reduced_equals_lifted_at_consistent_points(panda, tmp_path):
    _, surrogate = _panda_checkpoint(panda, tmp_path / "ck", (16, 12), "silu")
    task = get_task("arm-line")
    values = []
    for form in ("reduced", "lifted"):
        problem = build_problem(
            panda, task, ConfiguredObjective("suf-surrogate", surrogate=surrogate, form=form), knots=6
        )
        x = cold_start(problem)
        values.append(float(ca.Function("f", [problem.x], [problem.f])(x)))
        if form == "reduced":
            assert not any(name.startswith("surrogate_z") for name in problem.layout)
    assert values[0] == pytest.approx(values[1], abs=1e-9)


@pytest.mark.slow
def test_a_reduced_plan_solves_on_the_arm(panda, tmp_path):
    surrogate = load_surrogate(panda, "checkpoints/panda")
    objective = ConfiguredObjective("suf-surrogate", surrogate=surrogate)
    chain = plan(panda, get_task("arm-line"), objective, mesh=6).steps
    assert [r.objective for r in chain] == ["feasible", "torque", "suf-surrogate"]
    assert all(r.success for r in chain)
    assert "surrogate_z0" not in chain[-1].problem.layout


def test_an_ensemble_with_spread_and_trust_region_chains_exactly(panda, tmp_path):
    """The pessimistic cost through the features: gradient and Hessian against central differences."""
    from dataclasses import replace

    from surrogate.planning import fit_trust_region

    models = [_panda_checkpoint(panda, tmp_path / f"m{i}", (16, 12), "silu", seed=i)[0] for i in range(3)]
    base = load_surrogate(panda, tmp_path / "m0")
    meta = replace(base.meta, members=3, planning={"kappa": 0.8, "trust_weight": 0.5})
    rng = np.random.default_rng(2)
    X = rng.normal(size=(100, base.spec.dim))
    save_checkpoint(tmp_path / "ens", models, meta, fit_trust_region(X, 0.3))
    surrogate = load_surrogate(panda, tmp_path / "ens")
    assert len(surrogate.members) == 3 and surrogate.kappa == 0.8
    K = 3
    cost = ReducedCost(surrogate, np.zeros((K, 0)), np.zeros(0), 0.7)
    V = np.r_[np.tile(panda.q_nominal, K), rng.uniform(-5, 5, 7 * K)] + rng.normal(0, 0.05, 14 * K)
    g, H, h = cost.gradient(V), cost.hessian_blocks(V), 1e-6
    for i in range(0, 14 * K, 5):
        e = np.zeros_like(V)
        e[i] = h
        assert g[i] == pytest.approx((cost.total(V + e) - cost.total(V - e)) / (2 * h), rel=1e-5, abs=1e-6)
        column = (cost.gradient(V + e) - cost.gradient(V - e)) / (2 * h)
        k = i // 7 % K  # V = [vec Q, vec T]: entry i belongs to knot k
        rows = cost.blocks[k]
        local = list(rows).index(i)
        np.testing.assert_allclose(H[k][:, local], column[rows], rtol=1e-4, atol=1e-5)
