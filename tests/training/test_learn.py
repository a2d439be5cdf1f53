"""``suf learn``: the whole loop on a tiny panda run, killed mid-way and resumed without redoing a
finished step; its card records every round; a fooled plan is flagged and ``--strict`` exits 3."""

import json
import types

import numpy as np
import pytest
import torch

import training.learning.learn as learn_module
from bench.compare_report import summarise
from surrogate.checkpoint import load_ensemble, save_checkpoint
from training.cli.main import main
from training.cli.plan import below_warm_start
from training.learning.config import LearnConfig
from training.learning.learn import LearnRun, learn, measure_round
from training.learning.ship import ship

TINY = LearnConfig(robot="panda", stances=150, plans=4, round_plans=2, max_rounds=2, hidden=(16, 16),
                   members=2, epochs=30, finetune_epochs=10, knots=(6,))  # fmt: skip


@pytest.fixture(scope="module")
def interrupted_then_resumed(tmp_path_factory):
    """Kill the run at round 1's fine-tuning, then re-run it; count what each run did."""
    work = tmp_path_factory.mktemp("learn")
    calls = {"generate": [], "train": []}
    real_generate, real_train = learn_module.generate, None
    import training.learning.train as train_module

    real_train = train_module.train_surrogate

    def generate(cfg, folder, *a, **k):
        calls["generate"].append(folder.name)
        return real_generate(cfg, folder, *a, **k)

    def train(folders, out, *a, **k):
        calls["train"].append(out.name)
        if out.name == "round-1" and calls["train"].count("round-1") == 1:
            raise KeyboardInterrupt  # as a user's Ctrl-C
        return real_train(folders, out, *a, **k)

    mp = pytest.MonkeyPatch()
    mp.setattr(learn_module, "generate", generate)
    mp.setattr(train_module, "train_surrogate", train)
    with pytest.raises(KeyboardInterrupt):
        learn(LearnRun(TINY, work, workers=1, progress=False))
    first = dict(calls, generate=list(calls["generate"]), train=list(calls["train"]))
    rounds = learn(LearnRun(TINY, work, workers=1, progress=False))
    mp.undo()
    return work, first, calls, rounds


@pytest.mark.slow
def test_a_killed_run_continues_from_its_last_finished_step(interrupted_then_resumed):
    work, first, calls, rounds = interrupted_then_resumed
    assert first["generate"] == ["stances", "plans", "round-1"] and first["train"] == ["round-0", "round-1"]
    second_generate = calls["generate"][len(first["generate"]) :]
    second_train = calls["train"][len(first["train"]) :]
    assert second_generate == ["round-2"] and second_train == ["round-1"]  # nothing finished is redone
    state = json.loads((work / "learn.json").read_text())
    assert {"stances", "plans", "train-0", "round-1", "train-1", "round-2"} <= set(state["steps"])
    assert [r["round"] for r in rounds] == [0, 1]
    for r in rounds:
        assert r["compared"] >= 1 and np.isfinite(r["mean abs(ρ̂−ρ) [N]"])
        assert r["torque [N]"] > 0 and r["suf-exact [N]"] >= r["torque [N]"] - 1.0


@pytest.mark.slow
def test_measured_round_agrees_with_its_dataset_and_the_card_records_every_round(interrupted_then_resumed,
                                                                                 tmp_path):  # fmt: skip
    work, _, _, rounds = interrupted_then_resumed
    again = measure_round(work / "data" / "round-1", "affine")
    assert again == {k: v for k, v in rounds[0].items() if k in again}
    run = LearnRun(TINY, work, workers=1, progress=False)
    chosen = ship(run, rounds, tmp_path / "ck")
    models, meta, trust = load_ensemble(tmp_path / "ck")
    assert len(models) == 2 and trust is not None and meta.planning["kappa"] == TINY.kappa
    assert [r["round"] for r in meta.rounds] == [0, 1]
    assert sum(r["shipped"] for r in meta.rounds) == 1
    assert chosen["share of exact gain"] == max(r["share of exact gain"] for r in rounds)
    card = (tmp_path / "ck" / "card.md").read_text()
    assert "## Rounds" in card and "share of exact gain" in card
    assert (tmp_path / "ck" / "rounds.md").read_text().count("\n") >= 3


def test_a_changed_configuration_is_refused_in_the_same_work_folder(tmp_path):
    LearnRun(TINY, tmp_path, progress=False).save()
    with pytest.raises(Exception, match="another configuration"):
        LearnRun(LearnConfig(robot="panda", stances=151), tmp_path, progress=False)


def test_below_warm_start_names_both_numbers():
    chain = [types.SimpleNamespace(objective=o) for o in ("feasible", "torque", "suf-surrogate")]
    assert below_warm_start(chain, [40.0, 50.0, 51.0]) is None
    line = below_warm_start(chain, [40.0, 50.0, 22.7])
    assert "22.70 N" in line and "50.00 N" in line and "\n" not in line
    exact = [types.SimpleNamespace(objective=o) for o in ("feasible", "torque", "suf-exact")]
    assert below_warm_start(exact, [40.0, 50.0, 49.0]) is None  # only learned plans are flagged here


def test_compare_counts_instances_below_torque():
    def rec(objective, instance, suf):
        return {"robot": "panda", "task": "arm-line", "instance": instance, "objective": objective,
                "status": "Solve_Succeeded", "suf_mean": suf, "true_mean": suf, "ipopt_time": 1.0,
                "chain_time": 1.0, "setup_time": 1.0, "iterations": 10, "suf_min": suf, "true_min": suf,
                "pred_error_mean": 0.0, "pred_error_abs": 0.0}  # fmt: skip

    records = [rec("torque", 0, 40), rec("torque", 1, 40), rec("suf-exact", 0, 50), rec("suf-exact", 1, 50),
               rec("suf-surrogate", 0, 45), rec("suf-surrogate", 1, 39)]  # fmt: skip
    rows = {r["objective"]: r for r in summarise({"records": records})}
    assert rows["suf-surrogate"]["below_torque"] == 1 and rows["suf-exact"]["below_torque"] == 0
    assert rows["suf-surrogate"]["gain_share"] == pytest.approx(0.2)

    # the ρ* columns: the best exact planner is the exact row with the largest mean ρ*
    records += [rec("suf-vertex-12", 0, 60), rec("suf-vertex-12", 1, 40),
                rec("suf-vertex-42", 0, 52), rec("suf-vertex-42", 1, 52)]  # fmt: skip
    rows = {r["objective"]: r for r in summarise({"records": records})}
    assert rows["suf-exact"]["best_exact"] == "suf-vertex-42"  # means 52 > 50 (suf-exact, suf-vertex-12)
    assert rows["suf-vertex-12"]["true_ge_exact"] == 1 and rows["suf-vertex-42"]["true_ge_exact"] == 2
    assert rows["suf-vertex-12"]["true_beats_best_3pct"] == 1  # 60 ≥ 1.03·52; 40 < 53.56
    assert rows["suf-surrogate"]["true_vs_best"] == pytest.approx(42 / 52 - 1)
    assert rows["suf-surrogate"]["true_best_gain_share"] == pytest.approx(2 / 12)


@pytest.mark.slow
def test_a_fooled_plan_is_flagged_and_strict_exits_3(interrupted_then_resumed, tmp_path, capsys):
    """A network that predicts the SUF upside down: maximising it usually lowers the exact SUF below torque's.

    Whether this plan's local optimum lands below torque depends on the tiny network and the solver's path,
    so the claim is the flag's: the warning, ``below_warm_start`` and ``--strict``'s exit code all say what
    the exact SUF means of the chain say. The branch this instance does not reach is checked by
    :func:`below_warm_start`'s own tests."""
    work, _, _, _ = interrupted_then_resumed
    models, meta, trust = load_ensemble(work / "round-1")
    with torch.no_grad():
        for m in models:
            m.y_mean.copy_(2 * m.y_mean + 20.0 - m.y_mean)  # ρ̂' = (μ + 20) − σ·net: order reversed
            last = [layer for layer in m.net if isinstance(layer, torch.nn.Linear)][-1]
            last.weight.neg_(), last.bias.neg_()  # net' = −net (a negative y_std is refused at load)
    save_checkpoint(tmp_path / "upside-down", models, meta, trust)
    argv = ["plan", "--task", "arm-line", "--objective", "suf-surrogate", "--checkpoint",
            str(tmp_path / "upside-down"), "--knots", "6", "--kappa", "0", "--no-html"]  # fmt: skip
    assert main([*argv, "--out", str(tmp_path / "p1")]) == 0
    out = capsys.readouterr()
    summary = json.loads((tmp_path / "p1" / "summary.json").read_text())
    means = {c["objective"]: c["exact_suf_mean"] for c in summary["chain"]}
    below = means["suf-surrogate"] < means["torque"]
    assert summary["below_warm_start"] is below
    assert ("WARNING: the suf-surrogate plan's exact SUF mean" in out.out) is below
    assert ("WARNING" in out.err) is below
    assert main([*argv, "--strict", "--out", str(tmp_path / "p2")]) == (3 if below else 0)


def test_concave_networks_are_for_the_affine_suf_and_stay_out_of_old_configs():
    assert "concave" not in TINY.as_dict()
    assert LearnConfig(robot="panda", concave=True).as_dict()["concave"] is True
    with pytest.raises(Exception, match="concave networks are for the affine SUF"):
        LearnConfig(robot="panda", target="true", concave=True)
