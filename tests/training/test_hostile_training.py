"""``suf train`` and ``suf learn`` under hostile use (issue 28): an output folder of another kind is
never replaced, a checkpoint is replaced whole or not at all, bad sizes and devices are refused
before any work, diverged training and unmeasured or below-torque rounds ship nothing, and a
tampered ``model.pt`` is one ``error:`` line."""

import functools
import hashlib
import json
import shutil
import signal
import subprocess
import threading
from pathlib import Path

import pytest
import torch
from cli_subprocess import ROOT, SUF, refused, suf

pytestmark = pytest.mark.slow  # subprocesses and a tiny learn loop: `make test` runs them
CHECKPOINT_FILES = {"model.pt", "card.md", "manifest.json", "parity.png"}


def snapshot(folder: Path) -> dict:
    """Every file under ``folder`` and its SHA-256."""
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}  # fmt: skip


def leftovers(parent: Path) -> list[str]:
    """Staging or replaced folders a write left behind."""
    return [p.name for p in parent.iterdir() if ".staging-" in p.name or ".old-" in p.name]


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    folder = tmp_path_factory.mktemp("data") / "ds"
    r = suf("datagen", "--robot", "panda", "--samples", 150, "--shard-size", 75, "--workers", 1, "--quiet",
            "--out", folder)  # fmt: skip
    assert r.returncode == 0, r.stderr[-2000:]
    return folder


@pytest.fixture(scope="module")
def checkpoint(dataset, tmp_path_factory):
    folder = tmp_path_factory.mktemp("ck") / "ck"
    r = suf("train", "--data", dataset, "--out", folder, "--hidden", 8, "--epochs", 5, "--quiet")
    assert r.returncode == 0, r.stderr[-2000:]
    return folder


# -- 1. a dataset (or any other folder) is never replaced by a checkpoint --------------------------
def test_train_and_learn_never_replace_a_dataset(dataset, tmp_path):
    before = snapshot(dataset)
    for extra in ([], ["--overwrite"]):
        refused(
            suf("train", "--data", dataset, "--out", dataset, "--quiet", *extra),
            match="does not hold a checkpoint",
        )
        refused(suf("learn", "--robot", "panda", "--out", dataset, "--work", tmp_path / "w", *extra),
                match="does not hold a checkpoint")  # fmt: skip
    other = tmp_path / "notes"
    other.mkdir()
    (other / "todo.txt").write_text("mine")
    refused(
        suf("train", "--data", dataset, "--out", other, "--overwrite"), match="does not hold a checkpoint"
    )
    assert snapshot(dataset) == before and (other / "todo.txt").read_text() == "mine"
    assert not (tmp_path / "w").exists()


def test_overwrite_replaces_a_checkpoint_whole(dataset, checkpoint, tmp_path):
    ck = tmp_path / "ck"
    shutil.copytree(checkpoint, ck)
    (ck / "rounds.md").write_text("a stale table of another run")
    r = suf("train", "--data", dataset, "--out", ck, "--hidden", 8, "--epochs", 3, "--quiet", "--overwrite")
    assert r.returncode == 0, r.stderr[-2000:]
    assert {p.name for p in ck.iterdir()} == CHECKPOINT_FILES | {"tensorboard"} and not leftovers(tmp_path)


def test_an_interrupted_overwrite_keeps_the_old_checkpoint(dataset, checkpoint, tmp_path, monkeypatch):
    """Ctrl-C while the new checkpoint is being written (its parity plot), in process."""
    import training.learning.train as train_module
    from training.learning.config import FitConfig

    ck = tmp_path / "ck"
    shutil.copytree(checkpoint, ck)
    before = snapshot(ck)

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(train_module, "parity_plot", interrupted)
    with pytest.raises(KeyboardInterrupt):
        train_module.train_surrogate([str(dataset)], ck, (8,), fit_cfg=FitConfig(epochs=2), progress=False,
                                     overwrite=True)  # fmt: skip
    assert snapshot(ck) == before and not leftovers(tmp_path)


def test_ctrl_c_during_train_overwrite_keeps_the_old_checkpoint(dataset, checkpoint, tmp_path):
    ck = tmp_path / "ck"
    shutil.copytree(checkpoint, ck)
    before = snapshot(ck)
    argv = [SUF, "train", "--data", dataset, "--out", ck, "--hidden", 8, "--epochs", 100000, "--patience",
            100000, "--overwrite"]  # fmt: skip
    proc = subprocess.Popen(list(map(str, argv)), stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, cwd=ROOT,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))  # fmt: skip
    seen, started = bytearray(), threading.Event()

    def read():
        for chunk in iter(lambda: proc.stderr.read1(256), b""):
            seen.extend(chunk)
            if b"epoch" in seen:
                started.set()

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    try:
        assert started.wait(240), seen.decode(errors="replace")[-2000:]  # the progress bar: training runs
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=60)
        reader.join(timeout=10)
    finally:
        proc.kill()
    assert proc.returncode == 130, seen.decode(errors="replace")[-2000:]
    assert "Traceback" not in seen.decode(errors="replace")
    assert snapshot(ck) == before and not leftovers(tmp_path)


# -- 3-6. refused before the data loads, or failed with nothing written ------------------------------
NO_CUDA = not torch.cuda.is_available()


@pytest.mark.parametrize(
    "argv, match",
    [
        (["--device", "banana"], "--device"),
        pytest.param(["--device", "cuda"], "CUDA", marks=pytest.mark.skipif(not NO_CUDA, reason="has CUDA")),
        (["--hidden", 10**9], "--hidden"),
        (["--hidden", *[8] * 9], "--hidden takes 1 to 8"),
        (["--hidden", 4096, 4096, 4096, 4096], "hidden weights"),
        (["--members", 100], "--members"),
        (["--epochs", 10**9], "--epochs"),
        (["--batch", 10**12], "--batch"),
        (["--patience", 10**12], "--patience"),
        (["--lr", "1e300"], "--lr"),
        (["--members", 2, "--kappa", "inf"], "--kappa"),
        (["--members", 2, "--kappa", "1e300"], "--kappa"),  # finite, but no mean would count
        (["--trust-weight", "1e300"], "--trust-weight"),
        (["--members", 1, "--kappa", 1], "--members >= 2"),
        (["--concave", "--hidden", 1], "2 units wide"),
    ],
)
def test_train_refuses_before_the_data_loads(argv, match, tmp_path):
    junk = tmp_path / "junk"  # loading it would fail with another message: the refusal comes first
    junk.mkdir()
    (junk / "manifest.json").write_text("[1, 2]")
    refused(suf("train", "--data", junk, "--out", tmp_path / "o", "--quiet", *argv), match=match)
    assert not (tmp_path / "o").exists()


def test_train_data_must_be_dataset_folders(dataset, tmp_path):
    refused(suf("train", "--data", dataset / "manifest.json", "--out", tmp_path / "o"), match="is a file")
    refused(
        suf("train", "--data", dataset, tmp_path / "nothing", "--out", tmp_path / "o"), match="does not exist"
    )
    assert not (tmp_path / "o").exists()


def test_training_whose_every_epoch_diverged_writes_nothing(dataset, tmp_path, monkeypatch, capsys):
    import training.learning.fit as fit_module
    from training.cli.main import main

    real = fit_module._loss
    monkeypatch.setattr(fit_module, "_loss", lambda *a: real(*a) * float("nan"))  # every loss is NaN
    out = tmp_path / "o"
    assert main(["train", "--data", str(dataset), "--out", str(out), "--hidden", "8", "--epochs", "5",
                 "--quiet"]) == 3  # fmt: skip
    err = capsys.readouterr().err.strip()
    assert err.startswith("error:") and "diverged" in err and len(err.splitlines()) == 1, err
    assert not out.exists()


def test_planning_defaults_that_every_plan_fails_on_are_never_written_or_read(checkpoint, tmp_path):
    from surrogate.checkpoint import CheckpointMeta, load_ensemble, write_manifest
    from surrogate.errors import CheckpointError, InvalidConfig

    _, meta, _ = load_ensemble(checkpoint)
    fields = {f: getattr(meta, f) for f in CheckpointMeta.__dataclass_fields__}
    for planning in (
        {"kappa": float("inf")},
        {"trust_weight": float("nan")},
        {"kappa": -1.0},
        {"trust_weight": 1e300},
        {"kappa": "1"},
        {"beta": 0.0},
        {"kappa": 1.0},
    ):
        with pytest.raises(InvalidConfig, match="planning"):
            CheckpointMeta(**{**fields, "planning": planning})  # one member: kappa 1 is refused too
    tampered = tmp_path / "inf"
    shutil.copytree(checkpoint, tampered)
    payload = torch.load(tampered / "model.pt", weights_only=True)
    payload["meta"]["planning"] = {"kappa": float("inf"), "trust_weight": 0.0}
    torch.save(payload, tampered / "model.pt")
    write_manifest(tampered)  # the hash matches the tampered file
    with pytest.raises(CheckpointError, match="planning kappa"):
        load_ensemble(tampered)


# -- 7. a model.pt of another shape, its manifest rewritten to match ---------------------------------
@pytest.mark.parametrize("change", ["shape", "missing", "nan"])
def test_tampered_weights_with_a_matching_manifest_are_one_line(change, tmp_path):
    from surrogate.checkpoint import write_manifest

    ck = tmp_path / "panda"
    shutil.copytree(ROOT / "checkpoints" / "panda", ck)
    payload = torch.load(ck / "model.pt", weights_only=True)
    state = payload["state_dicts"][1]
    if change == "shape":
        state["net.0.weight"] = torch.zeros(7, state["net.0.weight"].shape[1], dtype=torch.float64)
    elif change == "missing":
        del state["net.2.bias"]
    else:
        state["net.2.weight"][0, 0] = float("nan")
    torch.save(payload, ck / "model.pt")
    write_manifest(ck)
    match = {"shape": "net.0.weight is (7,", "missing": "net.2.bias missing", "nan": "non-finite"}[change]
    r = suf("plan", "--task", "arm-line", "--objective", "suf-surrogate", "--checkpoint", ck, "--knots", 6,
            "--no-html", "--out", tmp_path / "p")  # fmt: skip
    line = refused(r, match=match)
    assert "member 1" in line and not (tmp_path / "p").exists()


def test_state_shapes_are_the_networks_own():
    from surrogate.checkpoint import state_shapes
    from surrogate.network.arrays import MLPConfig
    from surrogate.network.torch_module import SufMLP

    for config in (
        MLPConfig(in_dim=5, hidden=(3,)),
        MLPConfig(in_dim=4, hidden=(6, 5, 2), activation="tanh"),
        MLPConfig(in_dim=4, hidden=(6, 4), activation="softplus", concave_in=(1, 2), context=2),
    ):
        model = SufMLP(config)
        assert state_shapes(config) == {k: tuple(v.shape) for k, v in model.state_dict().items()}


# -- 2, 8. suf learn: every refusal before any work; its folders locked --------------------------------
LEARN = ["learn", "--robot", "panda", "--quiet", "--workers", "1"]


@pytest.mark.parametrize(
    "argv, match",
    [
        (["--members", 1], "--members >= 2"),  # the default --kappa 1 needs an ensemble
        (["--tasks", "pick-place"], "written for anymal_kinova"),
        (["--robot", "anymal_kinova", "--target", "cone"], "fixed-base"),
        (["--hidden", 10**9], "--hidden"),
        (["--hidden", *[8] * 9], "--hidden takes 1 to 8"),
        (["--stances", 10**12], "--stances"),
        (["--round-plans", 10**9], "--round-plans"),
        (["--gradients", 10**8], "--gradients"),
        (["--max-rounds", 10**6], "--max-rounds"),
        (["--kappa", "inf"], "--kappa"),
        (["--kappa", "1e300"], "--kappa"),
        (["--concave", "--hidden", 1], "2 units wide"),
    ],
)
def test_learn_refuses_its_whole_configuration_before_any_work(argv, match, tmp_path):
    refused(suf(*LEARN, *argv, "--out", tmp_path / "o", "--work", tmp_path / "w"), match=match)
    assert not (tmp_path / "w").exists() and not (tmp_path / "o").exists()


def test_learn_work_and_out_are_apart_and_the_work_is_a_learn_folder(dataset, checkpoint, tmp_path):
    w = tmp_path / "w"
    refused(suf(*LEARN, "--out", w, "--work", w), match="overlap")
    refused(suf(*LEARN, "--out", w / "ck", "--work", w), match="overlap")
    refused(suf(*LEARN, "--out", tmp_path / "o", "--work", dataset), match="holds no suf learn run")
    refused(suf(*LEARN, "--out", tmp_path / "o", "--work", checkpoint), match="holds no suf learn run")
    assert not w.exists() and not (tmp_path / "o").exists()


@pytest.mark.parametrize("held", ["--work", "--out"])
def test_a_second_learn_into_a_locked_folder_is_refused_at_once(held, tmp_path):
    from surrogate.files import exclusive

    w, o = tmp_path / "w", tmp_path / "o"
    with exclusive(w if held == "--work" else o, held):  # as another suf process would
        line = refused(suf(*LEARN, "--stances", 20, "--out", o, "--work", w), match="another suf process")
    assert held in line and not (w / "learn.json").exists() and not o.exists()


# -- 9, 10. an unmeasured round, or one below torque, is not shipped ----------------------------------
@pytest.fixture(scope="module")
def tiny_learn(tmp_path_factory):
    """A tiny real loop (arm-line on panda, 6 knots, 1 round), shipped with --ship-below-torque."""
    import training.learning.config as config_module
    from training.cli.main import main

    base = tmp_path_factory.mktemp("learn")
    mp = pytest.MonkeyPatch()
    tiny = functools.partial(config_module.LearnConfig, knots=(6,), epochs=30, finetune_epochs=10)
    mp.setattr(config_module, "LearnConfig", tiny)  # the CLI's LearnConfig, with a short mesh and fit
    argv = [*LEARN, "--tasks", "arm-line", "--stances", "60", "--plans", "3", "--round-plans", "2",
            "--max-rounds", "1", "--hidden", "8", "--members", "2", "--work", str(base / "work")]  # fmt: skip

    def run(out, *extra):
        return main([*argv, "--out", str(out), *map(str, extra)])

    assert run(base / "shipped", "--ship-below-torque") == 0
    yield base, run
    mp.undo()


def _one_error_line(capsys, match):
    err = capsys.readouterr().err.strip()
    assert err.startswith("error:") and len(err.splitlines()) == 1 and match in err, err
    return err


def test_a_run_whose_plans_all_failed_ships_nothing(tiny_learn, monkeypatch, capsys):
    import training.learning.rounds as rounds_module

    base, run = tiny_learn
    monkeypatch.setattr(rounds_module, "SOLVED", ())  # as on a robot none of whose plans solve
    capsys.readouterr()
    assert run(base / "unmeasured", "--ship-below-torque") == 3
    _one_error_line(capsys, "no round was measured")
    assert not (base / "unmeasured").exists()


def test_a_round_below_torque_ships_only_with_the_flag(tiny_learn, monkeypatch, capsys):
    import training.learning.learn as learn_module

    base, run = tiny_learn
    real = learn_module.measure_round

    def below(folder, target):
        record = real(folder, target)
        return {**record, "below torque": record["compared"]}  # every measured plan below torque

    monkeypatch.setattr(learn_module, "measure_round", below)
    capsys.readouterr()
    assert run(base / "below") == 3
    err = _one_error_line(capsys, "--ship-below-torque")
    assert str(base / "work" / "round-0") in err and not (base / "below").exists()
    assert run(base / "below", "--ship-below-torque") == 0
    assert {p.name for p in (base / "below").iterdir()} == CHECKPOINT_FILES | {"rounds.md"}


def test_learn_overwrite_replaces_its_checkpoint_whole(tiny_learn):
    base, run = tiny_learn
    shipped = base / "shipped"
    (shipped / "notes.txt").write_text("stale")
    assert run(shipped, "--ship-below-torque") == 2  # not without --overwrite
    assert run(shipped, "--ship-below-torque", "--overwrite") == 0
    assert {p.name for p in shipped.iterdir()} == CHECKPOINT_FILES | {"rounds.md"}
    state = json.loads((base / "work" / "learn.json").read_text())
    assert [r["round"] for r in state["steps"]["rounds"]] == [0] and not leftovers(base)
