"""The g_F cone volume as a learned target (DESIGN §4.1): datagen labels, suf learn, the chapter-3 bench."""

import numpy as np
import pytest

from datagen.labels import state_from_row
from datagen.run import DatagenConfig, generate
from datagen.storage import read_dataset
from surrogate.checkpoint import load_ensemble
from surrogate.errors import InvalidConfig
from training.cli.main import main
from trajopt.metrics.cone_volume import ForceCone, cone_volume

CONE = ForceCone((0.0, 1.0, 0.0), 40.0, 16)


def test_cone_labels_are_the_exact_volume_and_its_cube_root(tmp_path, panda):
    cfg = DatagenConfig(robot="panda", source="stances", samples=8, shard_size=4, label="cone", cone=CONE)
    manifest = generate(cfg, tmp_path, workers=1, progress=False)
    assert manifest["config"]["cone"] == CONE.as_dict() and manifest["counts"]["cone_status"] == {"solved": 8}
    rows = read_dataset(tmp_path)[0].to_pylist()
    for row in rows[:3]:
        volume = cone_volume(panda, state_from_row(panda, row), CONE).volume
        assert row["cone_volume"] == pytest.approx(volume, rel=1e-9)
        assert row["cone_root"] == pytest.approx(np.cbrt(volume), rel=1e-9)
        assert np.isfinite(row["rho"])  # the affine SUF is labelled too


def test_cone_labels_need_a_cone_and_a_fixed_base():
    with pytest.raises(InvalidConfig, match="cone label needs a force cone"):
        DatagenConfig(robot="panda", source="stances", samples=2, label="cone")
    with pytest.raises(InvalidConfig, match="fixed-base"):
        generate(DatagenConfig(robot="anymal_kinova", source="stances", samples=2, label="cone", cone=CONE),
                 "/tmp/never-written", workers=1, progress=False)  # fmt: skip


@pytest.fixture(scope="module")
def cone_learn(tmp_path_factory):
    root = tmp_path_factory.mktemp("cone")
    cone = ["--cone-axis", "0", "1", "0", "--cone-angle", "40", "--cone-faces", "16"]
    sizes = ["--stances", "300", "--plans", "3", "--round-plans", "2", "--max-rounds", "1", "--members", "2"]
    args = ["learn", "--robot", "panda", "--target", "cone", *cone, *sizes, "--workers", "1", "--quiet",
            "--out", str(root / "ck"), "--work", str(root / "w"),
            "--ship-below-torque"]  # fmt: skip  (what is shipped is checked, not how well a tiny run plans)
    assert main(args) == 0
    return root


@pytest.mark.slow
def test_suf_learn_ships_a_cone_surrogate_that_records_its_cone(cone_learn):
    models, meta, _ = load_ensemble(cone_learn / "ck")
    assert meta.target == "cone" and meta.training["cone"] == CONE.as_dict() and len(models) == 2
    assert "gain over torque [N]" in meta.rounds[0]
    assert "cone" in (cone_learn / "ck" / "card.md").read_text().splitlines()[2]


@pytest.mark.slow
def test_chapter3_refuses_a_checkpoint_of_another_cone(cone_learn):
    from bench.chapter3 import Chapter3Config, run_chapter3

    cfg = Chapter3Config(random_pairs=0, cone_checkpoints=(str(cone_learn / "ck"), None))  # default cone: 30°
    with pytest.raises(InvalidConfig, match="not the cone volume of"):
        run_chapter3(cfg, progress=False)


@pytest.mark.slow
def test_chapter3_runs_every_objective_and_judges_each_by_the_exact_metrics(cone_learn):
    from bench.chapter3 import Chapter3Config, run_chapter3, summarise, tables

    cfg = Chapter3Config(random_pairs=0, cone=CONE, cone_checkpoints=(str(cone_learn / "ck"), None))
    result = run_chapter3(cfg, progress=False)
    labels = [(r["payload"], r["label"]) for r in result["records"]]
    assert labels == [("none", g) for g in ("g_A", "g_B", "g_C", "g_D", "g_E", "g_F")] + [
        ("2 kg", g) for g in ("g_A", "g_B", "g_C", "g_D", "g_E")]  # fmt: skip
    for r in result["records"]:
        assert r["status"] in ("Solve_Succeeded", "Solved_To_Acceptable_Level"), r
        assert np.isfinite(r["cone_volume_mean"])
        if r["true_failed_knots"] == 0:  # fixed base: ρ* = the affine SUF
            assert r["true_mean"] == pytest.approx(r["suf_mean"], abs=0.05)
    rows = summarise(result)
    assert all(len(r["gE_minus_gD"]) == 3 for r in rows)
    assert "No g_F row for payload 2 kg" in tables(result)


@pytest.mark.slow
def test_plan_judges_a_cone_surrogate_by_the_cone_volume(cone_learn, tmp_path, capsys):
    import json

    out = tmp_path / "plan"
    args = ["plan", "--robot", "panda", "--task", "arm-line", "--objective", "suf-surrogate", "--knots", "6"]
    code = main([*args, "--checkpoint", str(cone_learn / "ck"), "--no-html", "--out", str(out)])
    text = capsys.readouterr().out
    assert code == 0 and "exact ∛cone volume mean along the trajectory" in text
    summary = json.loads((out / "summary.json").read_text())
    assert ("WARNING" in text) == summary["below_warm_start"]  # the warning reads the cone volume
