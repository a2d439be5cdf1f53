import casadi as ca
import numpy as np
import pandas as pd
import pytest
import torch

from datagen.run import DatagenConfig, generate
from surrogate.checkpoint import CheckpointMismatch, load_checkpoint
from surrogate.network.torch_module import predict
from training.cli.main import main
from training.learning.data import load_training_data, split_by_instance
from training.learning.fit import FitConfig
from training.learning.train import train_surrogate
from trajopt.transcription.surrogate_binding import load_surrogate


@pytest.fixture(scope="module")
def panda_data(tmp_path_factory):
    folder = tmp_path_factory.mktemp("panda-stances")
    generate(DatagenConfig("panda", "stances", 150, shard_size=75), folder, progress=False)
    return folder


@pytest.fixture(scope="module")
def panda_checkpoint(panda_data, tmp_path_factory):
    out = tmp_path_factory.mktemp("ck") / "panda-tiny"
    cfg = FitConfig(epochs=60, batch=32, patience=60)
    models, meta = train_surrogate([str(panda_data)], out, hidden=(32, 32), fit_cfg=cfg, progress=False)
    return out, models[0], meta


def test_split_keeps_instances_whole_and_is_seeded():
    groups = np.repeat([f"plans/0/{i}" for i in range(30)], 7)
    a, b = split_by_instance(groups, 3), split_by_instance(groups, 3)
    assert all(np.array_equal(x, y) for x, y in zip((a.train, a.val, a.test), (b.train, b.val, b.test)))
    parts = [set(groups[p]) for p in (a.train, a.val, a.test)]
    assert not (parts[0] & parts[1] or parts[0] & parts[2] or parts[1] & parts[2])
    assert sum(len(p) for p in (a.train, a.val, a.test)) == groups.size
    assert a.test.size > 0 and a.val.size > 0


def test_training_lowers_the_loss_and_beats_the_mean(panda_checkpoint, panda_data):
    out, model, meta = panda_checkpoint
    (epochs,) = meta.training["epochs run"]
    assert epochs >= 10
    test = meta.metrics["test"]
    data = load_training_data([str(panda_data)])
    assert test["rmse"] < 0.5 * np.std(data.y)  # far better than predicting the mean
    assert test["r2"] > 0.5 and (out / "parity.png").stat().st_size > 1000
    card = (out / "card.md").read_text()
    assert "panda" in card and meta.dataset_sha256 in card and "test · rmse" in card


def test_checkpoint_round_trip_predicts_identically(panda_checkpoint, panda_data, panda):
    out, model, meta = panda_checkpoint
    data = load_training_data([str(panda_data)])
    again, meta2 = load_checkpoint(out, robot="panda", urdf_sha256=panda.urdf_sha256, features=data.spec)
    assert np.array_equal(predict(model, data.X), predict(again, data.X))
    assert meta2 == meta and meta2.urdf_sha256 == panda.urdf_sha256


def test_the_same_seed_trains_the_same_networks_whatever_the_process_ran_before(panda_data, tmp_path):
    cfg = FitConfig(epochs=3, batch=32, patience=3)
    first, _ = train_surrogate([str(panda_data)], tmp_path / "a", hidden=(8,), fit_cfg=cfg, progress=False)
    torch.rand(1000)  # the global generator moves on, as after any other run in this process
    again, _ = train_surrogate([str(panda_data)], tmp_path / "b", hidden=(8,), fit_cfg=cfg, progress=False)
    for a, b in zip(first, again):
        assert all(torch.equal(x, y) for x, y in zip(a.state_dict().values(), b.state_dict().values()))


def test_casadi_knot_cost_equals_torch_with_gradients(panda_checkpoint, panda):
    out, model, _ = panda_checkpoint
    cost = load_surrogate(panda, out)
    f = cost.knot_function()
    rng = np.random.default_rng(0)
    q = panda.q_nominal + rng.uniform(-0.2, 0.2, panda.model.nq)
    tau = rng.uniform(-5, 5, panda.nj)
    args = [q, tau, np.zeros(0), np.zeros(0), np.zeros(0), 0.7]
    x = np.r_[q, tau, [0.0, 0.0, -1.0], 0.7]  # panda features: q, tau, gravity in base frame, mu
    value = float(f(*args))
    with torch.no_grad():
        assert value == pytest.approx(float(model(torch.as_tensor(x))), abs=1e-9)
    qs, ts = ca.SX.sym("q", panda.model.nq), ca.SX.sym("t", panda.nj)
    z = ca.vertcat(qs, ts)
    expr = f(qs, ts, ca.DM.zeros(0), ca.DM.zeros(0), ca.DM.zeros(0), 0.7)
    grad = ca.Function("g", [z], [ca.gradient(expr, z)])(np.r_[q, tau]).full().ravel()
    hess = ca.Function("h", [z], [ca.hessian(expr, z)[0]])(np.r_[q, tau]).full()
    xt = torch.as_tensor(x)
    n = panda.model.nq + panda.nj
    g_t = torch.func.grad(lambda v: model(v))(xt).detach().numpy()[:n]
    h_t = torch.func.hessian(lambda v: model(v))(xt).detach().numpy()[:n, :n]
    np.testing.assert_allclose(grad, g_t, atol=1e-6)
    np.testing.assert_allclose(hess, h_t, atol=1e-6)


def test_checkpoint_for_another_robot_or_features_is_refused(panda_checkpoint, anymal):
    out, _, meta = panda_checkpoint
    with pytest.raises(CheckpointMismatch, match="robot is 'panda', expected 'anymal_kinova'") as err:
        load_surrogate(anymal, out)
    assert "features" in str(err.value) and "URDF" in str(err.value)
    from surrogate.features import FeatureSpec

    with pytest.raises(CheckpointMismatch, match="features"):
        load_checkpoint(out, features=FeatureSpec(7, 1, False))


def test_fine_tuning_from_init_keeps_the_architecture(panda_checkpoint, panda_data, tmp_path):
    out, model, meta = panda_checkpoint
    cfg = FitConfig(epochs=5, batch=32)
    (tuned,), tuned_meta = train_surrogate([str(panda_data)], tmp_path / "ft", fit_cfg=cfg, init=str(out),
                                        progress=False)  # fmt: skip
    assert tuned.config == model.config and tuned_meta.training["init"] == str(out)
    assert torch.equal(tuned.x_mean, model.x_mean)


def test_tiny_surrogate_plan_solves_and_reports_the_exact_suf(panda_checkpoint, tmp_path, capsys):
    out, _, _ = panda_checkpoint
    argv = ["plan", "--task", "arm-line", "--objective", "suf-surrogate", "--checkpoint", str(out),
            "--knots", "6", "--no-html", "--out", str(tmp_path / "plan")]  # fmt: skip
    assert main(argv) == 0
    text = capsys.readouterr().out
    assert "suf-surrogate" in text and "exact SUF" in text and "surrogate prediction" in text


def test_surrogate_objective_needs_a_checkpoint_of_the_same_robot(panda_checkpoint, capsys):
    out, _, _ = panda_checkpoint
    assert (
        main(["plan", "--task", "pick-place", "--objective", "suf-surrogate", "--checkpoint", str(out)]) == 2
    )
    assert "does not match" in capsys.readouterr().err
    assert main(["plan", "--task", "arm-line", "--objective", "suf-surrogate"]) == 2
    assert "--checkpoint" in capsys.readouterr().err


def test_lifted_surrogate_objective_equals_the_network_at_consistent_points(panda_checkpoint, panda):
    from trajopt.transcription.initial_guess import cold_start
    from trajopt.transcription.objectives.base import TORQUE_REGULARISER
    from trajopt.transcription.objectives.configured import ConfiguredObjective
    from trajopt.transcription.problem import build_problem
    from trajopt.transcription.solve import trajectory_of
    from trajopt.transcription.surrogate_binding import predict_trajectory
    from trajopt.transcription.tasks import get_task

    out, _, _ = panda_checkpoint
    cost = load_surrogate(panda, out)
    configured = ConfiguredObjective("suf-surrogate", surrogate=cost, form="lifted")
    problem = build_problem(panda, get_task("arm-line"), configured, knots=6)
    x = cold_start(problem)
    traj = {name: problem.unpack(x, name) for name in problem.layout}
    f = float(ca.Function("f", [problem.x], [problem.f])(x))
    torque = (np.sum(traj["tau"] ** 2) + np.sum(traj["lam"] ** 2)) / 5
    expected = -np.mean(predict_trajectory(cost, trajectory_of(problem, traj))) + TORQUE_REGULARISER * torque
    assert f == pytest.approx(expected, abs=1e-9)
    g = np.array(ca.Function("g", [problem.x], [problem.g])(x)).ravel()
    layers = [b for b in problem.blocks if b.name.startswith("surrogate layer")]
    assert layers and max(np.abs(g[b.start : b.stop]).max() for b in layers) < 1e-9


@pytest.fixture(scope="module")
def panda_true(tmp_path_factory):
    data_dir = tmp_path_factory.mktemp("panda-both")
    generate(DatagenConfig("panda", "stances", 60, shard_size=30, label="both"), data_dir, progress=False)
    out = tmp_path_factory.mktemp("ck") / "panda-true"
    cfg = FitConfig(epochs=5, batch=16, patience=5)
    _, meta = train_surrogate([str(data_dir)], out, hidden=(8,), fit_cfg=cfg, progress=False, target="true")
    return data_dir, out, meta


def test_target_true_learns_rho_true_and_says_so(tmp_path, panda_true):
    data_dir, out, meta = panda_true
    affine_only = tmp_path / "affine"
    generate(DatagenConfig("panda", "stances", 4, shard_size=4), affine_only, progress=False)
    data = load_training_data([str(data_dir)], target="true")
    table = pd.read_parquet(data_dir / "data")
    assert data.target == "true" and np.allclose(np.sort(data.y), np.sort(table.rho_true_lower))
    assert meta.target == "true" and "target: `true`" in (out / "card.md").read_text()
    with pytest.raises(CheckpointMismatch, match="target is 'true', expected 'affine'"):
        load_checkpoint(out, target="affine")
    assert main(["train", "--data", str(affine_only), "--target", "true", "--quiet", "--out",
                 str(tmp_path / "x")]) == 2  # fmt: skip


def test_compare_judges_every_objective_by_both_exact_metrics(panda_checkpoint, panda_true):
    from bench.compare import CompareConfig, run_compare
    from bench.compare_report import summarise, tables

    cfg = CompareConfig(tasks={"panda": ("arm-line",)}, checkpoints={"panda": str(panda_checkpoint[0])},
                        true_checkpoints={"panda": str(panda_true[1])}, instances=1, knots=6,
                        inference_states=100)  # fmt: skip
    result = run_compare(cfg, progress=False)
    objectives = [r["objective"] for r in result["records"]]
    assert objectives == ["torque", "suf-exact", "suf-surrogate", "suf-surrogate-true"]
    for r in result["records"]:
        assert r["true_failed_knots"] == 0
        assert r["true_mean"] == pytest.approx(r["suf_mean"], abs=0.05)  # fixed base: ρ* = ρ_affine
    assert result["checkpoints"]["panda"]["suf-surrogate-true"]["target"] == "true"
    rows = summarise(result)
    exact = next(r for r in rows if r["objective"] == "suf-exact")
    assert exact["time_vs_exact"] == 1.0 and exact["true_vs_exact"] == 0.0
    assert "ρ* mean [N]" in tables(result)


def test_the_true_suf_compare_runs_suf_vertex_and_the_true_surrogate_only(panda_true):
    from bench.compare import CompareConfig, run_compare
    from bench.compare_report import true_tables

    cfg = CompareConfig(tasks={"panda": ("arm-line",)}, true_checkpoints={"panda": str(panda_true[1])},
                        instances=1, knots=6, target="true", vertex_directions=(12,))  # fmt: skip
    result = run_compare(cfg, progress=False)
    assert [r["objective"] for r in result["records"]] == ["torque", "suf-exact", "suf-vertex-12",
                                                           "suf-surrogate-true"]  # fmt: skip
    vertex = result["records"][2]
    # warm-started from suf-exact: its chain time includes suf-exact's solve
    assert vertex["chain_time"] > vertex["ipopt_time"] + result["records"][1]["ipopt_time"]
    assert "≥ +3 % over best exact" in true_tables(result) and result["inference"] == {}


def test_a_concave_surrogate_trains_plans_and_refuses_a_mixed_fine_tune(panda_data, panda_checkpoint,
                                                                        tmp_path):  # fmt: skip
    from surrogate.errors import InvalidConfig
    from surrogate.network.explicit import mlp_derivatives
    from surrogate.network.torch_module import mlp_arrays
    from tests.reference import sign_violation

    cfg = FitConfig(epochs=30, batch=32, patience=30)
    (model,), meta = train_surrogate([str(panda_data)], tmp_path / "cc", hidden=(24, 24), fit_cfg=cfg,
                                     progress=False, concave=True)  # fmt: skip
    forces = list(meta.features.force_indices())
    assert meta.config.activation == "softplus" and meta.config.concave_in == tuple(forces)
    assert meta.config.context == 12 and sign_violation(meta.config, mlp_arrays(model).weights) == 0.0
    data = load_training_data([str(panda_data)])
    H = mlp_derivatives(mlp_arrays(model), data.X[:50]).hessian[:, forces][:, :, forces]
    assert np.linalg.eigvalsh(H).max() <= 1e-9
    assert meta.metrics["test"]["r2"] > 0.5
    with pytest.raises(InvalidConfig, match="is concave in the forces: fine-tune it with --concave"):
        train_surrogate([str(panda_data)], tmp_path / "ft", fit_cfg=cfg, init=str(tmp_path / "cc"),
                        progress=False)  # fmt: skip
    with pytest.raises(InvalidConfig, match="is not concave in the forces: fine-tune it without"):
        train_surrogate([str(panda_data)], tmp_path / "ft", fit_cfg=cfg, init=str(panda_checkpoint[0]),
                        progress=False, concave=True)  # fmt: skip
    plan = ["plan", "--robot", "panda", "--task", "arm-line", "--objective", "suf-surrogate", "--knots", "5",
            "--checkpoint", str(tmp_path / "cc"), "--no-html", "--out", str(tmp_path / "plan")]  # fmt: skip
    assert main(plan) == 0
