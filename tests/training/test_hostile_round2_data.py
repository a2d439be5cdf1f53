"""Round 2 of issue 28 (datasets, training, learn, checkpoints): what the hostile campaign still found.

Each case runs as a user runs it (a subprocess through the installed ``suf``), except the tiny learn
loop, which runs in-process with a short mesh and fit (as in test_hostile_training.py)."""

import functools
import json
import subprocess
from pathlib import Path

import pytest
from cli_subprocess import ROOT, SUF, refused, suf

pytestmark = pytest.mark.slow  # one subprocess per case: `make test` runs them, `make test-fast` does not


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    folder = tmp_path_factory.mktemp("data") / "ds"
    r = suf("datagen", "--robot", "panda", "--samples", 40, "--workers", 1, "--quiet", "--out", folder)
    assert r.returncode == 0, r.stderr[-2000:]
    return folder


@pytest.fixture(scope="module")
def checkpoint(dataset, tmp_path_factory):
    folder = tmp_path_factory.mktemp("ck") / "ck"
    r = suf("train", "--data", dataset, "--out", folder, "--hidden", 8, "--epochs", 3, "--quiet")
    assert r.returncode == 0, r.stderr[-2000:]
    return folder


def _strict_json(path: Path):
    def no_constant(name):
        raise AssertionError(f"{path} holds bare {name} (not strict JSON)")

    return json.loads(path.read_text(), parse_constant=no_constant)


# -- 4, 20. learn.json: the datasets each round trained on, strict JSON; the count of planned instances --
@pytest.mark.filterwarnings("ignore")
def test_learn_records_its_datasets_in_strict_json_and_counts_what_it_planned(tmp_path, monkeypatch, capsys):
    import training.learning.config as config_module
    import training.learning.rounds as rounds_module
    from training.cli.main import main

    tiny = functools.partial(config_module.LearnConfig, knots=(6,), epochs=5, finetune_epochs=3)
    monkeypatch.setattr(config_module, "LearnConfig", tiny)
    monkeypatch.setattr(rounds_module, "SOLVED", ())  # no plan counts as solved: every score is NaN
    work = tmp_path / "work"
    argv = ["learn", "--robot", "panda", "--quiet", "--workers", "1", "--tasks", "arm-line",
            "--stances", "20", "--plans", "2", "--round-plans", "2", "--max-rounds", "1", "--hidden", "8",
            "--members", "1", "--kappa", "0",
            "--work", str(work), "--out", str(tmp_path / "out")]  # fmt: skip
    for _ in range(2):  # the second run resumes from the strict learn.json (same configuration)
        capsys.readouterr()
        assert main(argv) == 3
        err = capsys.readouterr().err.strip()
        assert err.startswith("error:") and len(err.splitlines()) == 1, err
        assert "0 of the 2 fresh instances planned" in err, err
        state = _strict_json(work / "learn.json")
        assert state["steps"]["train-0"]["datasets"] == ["stances", "plans"]
        assert state["steps"]["rounds"][0]["share of exact gain"] is None
        assert state["steps"]["rounds"][0]["planned"] == 2


# -- 19. a corrupt checkpoint whose manifest matches: refused at load, not by IPOPT -----------------------
@pytest.mark.parametrize("change", ["x_std zero", "y_std negative", "radius nan", "precision inf"])
def test_corrupt_normalisation_or_trust_region_is_refused_at_load(checkpoint, change, tmp_path):
    import shutil

    import torch

    from surrogate.checkpoint import write_manifest

    ck = tmp_path / "ck"
    shutil.copytree(checkpoint, ck)
    payload = torch.load(ck / "model.pt", weights_only=True)
    state = payload["state_dicts"][0]
    if change == "x_std zero":
        state["x_std"][0] = 0.0
    elif change == "y_std negative":
        state["y_std"].fill_(-1.0)
    elif change == "radius nan":
        payload["trust"]["radius"] = float("nan")
    else:
        payload["trust"]["precision"][0][0] = float("inf")
    torch.save(payload, ck / "model.pt")
    write_manifest(ck)  # the manifest matches the corrupt file
    r = suf("plan", "--task", "arm-line", "--objective", "suf-surrogate", "--checkpoint", ck, "--knots", 6,
            "--no-html", "--out", tmp_path / "p")  # fmt: skip
    match = {"x_std zero": "x_std", "y_std negative": "y_std"}.get(change, "trust region")
    refused(r, match=match)
    assert not (tmp_path / "p").exists()


# -- 3. the same dataset twice in one --data: refused, not read twice ------------------------------------
@pytest.mark.parametrize("how", ["same path", "another spelling", "a symlink", "a copy"])
def test_train_refuses_the_same_dataset_twice(dataset, how, tmp_path):
    import shutil

    twin = {"same path": dataset, "another spelling": f"{dataset}/../ds/"}.get(how)
    if how == "a symlink":
        twin = tmp_path / "link"
        twin.symlink_to(dataset)
    elif how == "a copy":
        twin = tmp_path / "copy"
        shutil.copytree(dataset, twin)
    match = "same dataset" if how == "a copy" else "same folder"
    refused(suf("train", "--data", dataset, twin, "--out", tmp_path / "o", "--quiet"), match=match)
    assert not (tmp_path / "o").exists()


# -- 11. a Ray cluster that cannot be reached, or no Ray: one error line, exit 2, nothing written ---------
FAKE_RAY = {  # a stand-in `ray` package (no network, no timing): one that cannot connect, one not installed
    "unreachable": 'def init(**kwargs):\n    raise ConnectionError(f"Failed to connect to Ray cluster at '
    "{kwargs['address']}\\nmore detail\")\n\n\ndef shutdown():\n    pass\n",
    "no ray": "raise ImportError('no ray here')\n",
}


@pytest.mark.parametrize("case", list(FAKE_RAY))
def test_datagen_ray_that_cannot_start_writes_nothing(case, tmp_path):
    import os

    fake = tmp_path / "fake" / "ray"
    fake.mkdir(parents=True)
    (fake / "__init__.py").write_text(FAKE_RAY[case])
    env = {**os.environ, "PYTHONPATH": str(fake.parent)}
    out = tmp_path / "ds"
    argv = ["datagen", "--robot", "panda", "--samples", 3, "--quiet", "--backend", "ray", "--out", out,
            "--address", "1.2.3.4:1"]  # fmt: skip
    r = subprocess.run([SUF, *map(str, argv)], capture_output=True, text=True, cwd=ROOT, timeout=300, env=env)
    refused(r, match="1.2.3.4:1" if case == "unreachable" else "needs Ray")
    assert not out.exists()


# -- 14. an option that does not apply is refused, naming it, not silently ignored -----------------------
IGNORED_DATAGEN = [
    (["--objective", "torque"], "--objective"),
    (["--checkpoint", "checkpoints/panda"], "--checkpoint"),
    (["--task", "arm-line"], "--task"),
    (["--max-iter", "5"], "--max-iter"),
    (["--tol", "0.5"], "--tol"),
    (["--tol", "0.5", "--label", "best"], "--tol"),
    (["--cone-angle", "45"], "--cone-angle"),
    (["--cone-faces", "8", "--label", "true"], "--cone-faces"),
    (["--cone-axis", "0", "0", "1"], "--cone-axis"),
]


@pytest.mark.parametrize("extra, flag", IGNORED_DATAGEN, ids=[" ".join(a) for a, _ in IGNORED_DATAGEN])
def test_datagen_refuses_options_that_do_not_apply(extra, flag, tmp_path):
    out = tmp_path / "ds"
    line = refused(suf("datagen", "--robot", "panda", "--samples", 2, "--out", out, *extra), match=flag)
    assert not out.exists(), line


def test_relabelling_refuses_samples(dataset, tmp_path):
    out = tmp_path / "re"
    argv = ["datagen", "--robot", "panda", "--source", "dataset", "--from", dataset, "--out", out]
    refused(suf(*argv, "--samples", 5), match="--samples")
    refused(suf(*argv, "--objective", "torque"), match="--objective")
    assert not out.exists()


@pytest.mark.parametrize("extra", [["--hidden", "32"], ["--activation", "tanh"]])
def test_train_refuses_architecture_options_with_init(dataset, checkpoint, extra, tmp_path):
    r = suf("train", "--data", dataset, "--init", checkpoint, "--out", tmp_path / "o", "--quiet", *extra)
    refused(r, match=f"{extra[0]} does not apply with --init")
    assert not (tmp_path / "o").exists()


def test_learn_refuses_cone_options_without_the_cone_target(tmp_path):
    w, o = tmp_path / "w", tmp_path / "o"
    r = suf("learn", "--robot", "panda", "--cone-angle", 40, "--out", o, "--work", w)
    refused(r, match="--cone-angle applies only with --target cone")
    assert not o.exists() and not w.exists()


# -- 18. --cone-angle: the parser's range is the open interval the cone accepts ---------------------------
@pytest.mark.parametrize("command", ["datagen", "learn"])
def test_cone_angle_of_90_is_refused_by_the_parser(command, tmp_path):
    argv = [command, "--robot", "panda", "--cone-angle", 90, "--out", tmp_path / "o"]
    refused(suf(*argv, *(["--label", "cone", "--samples", 2] if command == "datagen" else [])), match="< 90")
    assert not (tmp_path / "o").exists()
