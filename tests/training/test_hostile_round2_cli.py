"""Round 2 of the hostile campaign (issue 28): bench, rl, analyze and plan commands, through `suf`."""

import json
from pathlib import Path

import numpy as np
import pytest
from cli_subprocess import ROOT, refused, suf

pytestmark = pytest.mark.slow  # one subprocess per case: `make test` runs them, `make test-fast` does not


def test_bench_refuses_an_existing_out_file_unless_overwrite(tmp_path):
    precious = tmp_path / "afile"
    precious.write_text("precious\n")
    refused(suf("bench", "suf", "--robot", "panda", "--states", "2", "--repeats", "1", "--out", precious),
            match="--overwrite")  # fmt: skip
    assert precious.read_text() == "precious\n" and not (tmp_path / "afile.json").exists()
    sibling = tmp_path / "t.json"  # the JSON beside the table is an output too
    sibling.write_text("{}")
    refused(
        suf("bench", "suf", "--robot", "panda", "--states", "2", "--out", tmp_path / "t.md"), match="t.json"
    )
    assert sibling.read_text() == "{}"
    done = suf("bench", "suf", "--robot", "panda", "--states", "2", "--repeats", "1", "--out", precious,
               "--overwrite")  # fmt: skip
    assert done.returncode == 0, done.stderr[-2000:]
    assert "precious" not in precious.read_text() and json.loads((tmp_path / "afile.json").read_text())
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temporary file left


@pytest.mark.parametrize("argv", [("bench", "results", "--root", "."), ("rl", "bench", "--steps", "1")])
def test_other_file_outputs_refuse_an_existing_file(tmp_path, argv):
    out = tmp_path / "R.md"
    out.write_text("keep\n")
    refused(suf(*argv, "--out", out), match="--overwrite")
    assert out.read_text() == "keep\n"


def test_rl_curves_refuses_an_existing_png(tmp_path):
    out = tmp_path / "c.png"
    out.write_bytes(b"keep")
    refused(suf("rl", "curves", tmp_path / "norun", "--out", out), match="--overwrite")
    assert out.read_bytes() == b"keep"


def test_rl_train_bounds_the_environments(tmp_path):
    refused(suf("rl", "train", "--envs", "100000", "--timesteps", "10000000", "--out", tmp_path / "r"),
            match="--envs")  # fmt: skip
    assert not (tmp_path / "r").exists()


def fake_output(folder: Path, *names: str) -> Path:
    """A folder marked as some command's output (the refusals come before any file is read)."""
    folder.mkdir(parents=True)
    for name in names:
        (folder / name).write_text("{}")
    return folder


def test_rl_eval_refuses_an_out_holding_another_output(tmp_path):
    plan = fake_output(tmp_path / "pl", "summary.json")
    run = fake_output(tmp_path / "other_run", "run.json")
    for out in (plan, run, fake_output(tmp_path / "misc", "notes.txt")):
        refused(suf("rl", "eval", tmp_path / "norun", "--out", out, "--overwrite"), match=str(out))
        assert not (out / "eval.md").exists()


@pytest.mark.parametrize(
    "argv",
    [
        ("plan", "--robot", "panda", "--task", "arm-line", "--knots", "5"),
        ("analyze", "x.npz"),
        ("rl", "train", "--timesteps", "100"),
        ("bench", "suf", "--robot", "panda", "--states", "2"),
    ],
)
@pytest.mark.parametrize("marker", ["summary.json", "analysis.json", "run.json", "eval.json"])
def test_no_output_inside_a_plan_analysis_or_run(tmp_path, argv, marker):
    holder = fake_output(tmp_path / "holder", marker)
    nested = holder / "sub" / ("t.md" if argv[0] == "bench" else "x")
    refused(suf(*argv, "--out", nested), match="is inside")
    assert sorted(p.name for p in holder.iterdir()) == [marker]


def test_bench_results_refuses_a_root_without_bench(tmp_path):
    for root in (tmp_path / "nonexist", tmp_path):
        refused(suf("bench", "results", "--root", root, "--out", tmp_path / "R.md"), match=str(root))
    assert not (tmp_path / "R.md").exists()


def test_bench_rounds_refuses_a_stance_dataset(tmp_path):
    data = tmp_path / "ds"
    made = suf("datagen", "--robot", "panda", "--samples", "10", "--workers", "1", "--out", data)
    assert made.returncode == 0, made.stderr[-2000:]
    refused(suf("bench", "rounds", "--data", data, "--out", tmp_path / "r.md"), match="suf-surrogate plan")
    assert not (tmp_path / "r.md").exists()


@pytest.mark.parametrize(
    "q, match", [([0, 0, 10, 0, 0, 0, 0], "position limits"), ([1e308] * 7, "not a physical configuration")]
)
def test_suf_refuses_a_state_outside_the_position_limits(tmp_path, q, match):
    state = tmp_path / "s.json"
    state.write_text(json.dumps({"q": q}))
    refused(suf("suf", "--robot", "panda", "--state", state), match=match)


@pytest.fixture(scope="module")
def small_plan(tmp_path_factory):
    out = tmp_path_factory.mktemp("plan") / "pl"
    made = suf("plan", "--robot", "panda", "--task", "arm-line", "--knots", "5", "--objective", "torque",
               "--no-html", "--out", out)  # fmt: skip
    assert made.returncode == 0, made.stderr[-2000:]
    return out


@pytest.mark.parametrize(
    "key, change, match",
    [
        ("q", lambda q: np.full_like(q, 1e300), "not a physical configuration"),
        ("q", lambda q: q + 10.0, "position limits"),
        ("t", lambda t: t[::-1].copy(), "t must increase"),
    ],
)
def test_analyze_refuses_a_non_physical_trajectory(small_plan, tmp_path, key, change, match):
    npz = dict(np.load(small_plan / "trajectory.npz"))
    npz[key] = change(npz[key])
    bad = tmp_path / "trajectory.npz"
    np.savez(bad, **npz)
    refused(suf("analyze", bad, "--out", tmp_path / "an"), match=match)
    assert not (tmp_path / "an").exists()


def test_analyze_names_what_its_input_is_not(tmp_path):
    foreign = tmp_path / "foreign.npz"
    np.savez(foreign, a=np.arange(3))
    refused(suf("analyze", foreign, "--out", tmp_path / "a"), match="is not a trajectory written by suf plan")
    refused(suf("analyze", tmp_path / "nonexist", "--out", tmp_path / "a"), match="does not exist")
    (tmp_path / "folder").mkdir()
    refused(suf("analyze", tmp_path / "folder", "--out", tmp_path / "a"), match="holds no trajectory.npz")


@pytest.mark.parametrize(
    "extra, flag",
    [
        (("--kappa", "1", "--strict"), "--kappa, --strict"),
        (("--trust-weight", "2"), "--trust-weight"),
        (("--checkpoint", "checkpoints/panda"), "--checkpoint"),
        (("--surrogate-form", "lifted"), "--surrogate-form"),
    ],
)
def test_plan_refuses_learned_cost_options_without_a_learned_cost(tmp_path, extra, flag):
    argv = ("plan", "--robot", "panda", "--task", "arm-line", "--objective", "torque", "--knots", "5")
    refused(suf(*argv, *extra, "--out", tmp_path / "p"), match=flag)
    assert not (tmp_path / "p").exists()


@pytest.mark.parametrize(
    "robots, checkpoint, match",
    [
        (("panda",), "/nonexist/ck", "/nonexist/ck"),  # a bare path is the only robot's
        (("panda",), "panda=/nonexist/ck", "/nonexist/ck"),
        (("panda",), "nobody=/nonexist/ck", "compared robots"),
        (("panda", "anymal_kinova"), "/nonexist/ck", "ROBOT=PATH"),
    ],
)
def test_bench_compare_checkpoint_keys(tmp_path, robots, checkpoint, match):
    argv = [a for r in robots for a in ("--robot", r)]
    result = suf("bench", "compare", *argv, "--checkpoint", checkpoint, "--instances", "1", "--knots", "5",
                 "--no-true", "--quiet", "--out", tmp_path / "c.md")  # fmt: skip
    refused(result, match=match)


def test_bench_levers_names_the_robot_without_a_checkpoint(tmp_path):
    result = suf("bench", "levers", "--robot", "bench/specs/panda-2kg.toml", "--knots", "5", "--tasks",
                 "arm-line", "--out", tmp_path / "l.md")  # fmt: skip
    line = refused(result, match="checkpoints/panda")
    assert "anymal" not in line and "--checkpoint none" in line


def test_one_rl_run_given_twice_is_not_two_seeds(tmp_path):
    run = ROOT / "checkpoints" / "rl-ppo-v1"
    refused(suf("rl", "curves", run, f"{run}/", "--out", tmp_path / "c.png"), match="given twice")
    assert not (tmp_path / "c.png").exists()
