"""Bad inputs through the installed ``suf``: one ``error:`` line, the documented exit code, no
traceback, and nothing left behind (issue 12). Each case is a subprocess, as a user runs it."""

import json
import shutil
import signal
import subprocess
import time

import pytest
from cli_subprocess import ROOT, SUF, refused, suf

pytestmark = pytest.mark.slow  # one subprocess per case: `make test` runs them, `make test-fast` does not


@pytest.fixture(scope="module")
def nominal_state(tmp_path_factory):
    folder = tmp_path_factory.mktemp("state")
    assert suf("suf", "--json", folder / "r.json").returncode == 0
    return json.loads((folder / "r.json").read_text())["state"]


def _toml(tmp_path, name, **fields):
    base = {
        "name": name,
        "urdf": "panda_description/urdf/panda.urdf",
        "floating_base": False,
        "ee_frame": "panda_hand_tcp",
        "srdf": "panda_description/srdf/panda.srdf",
        "srdf_state": "default",
        "locked_joints": ["panda_finger_joint1", "panda_finger_joint2"],
    }
    base.update(fields)

    def value(v):
        if isinstance(v, str):
            return json.dumps(v)
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, list):
            return "[" + ", ".join(value(x) for x in v) + "]"
        if isinstance(v, dict):
            return "{ " + ", ".join(f"{k} = {value(x)}" for k, x in v.items()) + " }"
        return repr(v)

    path = tmp_path / f"{name}.toml"
    path.write_text("".join(f"{k} = {value(v)}\n" for k, v in base.items()))
    return path


# -- the five defects ---------------------------------------------------------------------
def test_a_damaged_checkpoint_is_refused(tmp_path):
    copy = tmp_path / "panda"
    shutil.copytree(ROOT / "checkpoints" / "panda", copy)
    data = bytearray((copy / "model.pt").read_bytes())
    mid = len(data) // 2
    data[mid : mid + 64] = bytes(b ^ 0xFF for b in data[mid : mid + 64])
    (copy / "model.pt").write_bytes(bytes(data))
    out = tmp_path / "plan"
    r = suf(
        "plan",
        "--task",
        "arm-line",
        "--knots",
        "3",
        "--objective",
        "suf-surrogate",
        "--checkpoint",
        copy,
        "--out",
        out,
    )
    refused(r, match="SHA-256 mismatch")
    assert not out.exists()


def test_datagen_refuses_a_foreign_shard(tmp_path):
    src = tmp_path / "anymal"
    assert (
        suf(
            "datagen",
            "--robot",
            "anymal_kinova",
            "--samples",
            "2",
            "--shard-size",
            "2",
            "--workers",
            "1",
            "--quiet",
            "--out",
            src,
        ).returncode
        == 0
    )
    target = tmp_path / "panda"
    (target / "data").mkdir(parents=True)
    shutil.copy(src / "data" / "shard-00000.parquet", target / "data")
    r = suf(
        "datagen",
        "--robot",
        "panda",
        "--source",
        "stances",
        "--samples",
        "20",
        "--shard-size",
        "10",
        "--workers",
        "1",
        "--quiet",
        "--out",
        target,
    )
    refused(r, match="not written for this configuration")
    assert not (target / "manifest.json").exists()
    (target / "data" / "shard-00000.parquet").unlink()
    (target / "data" / "notes.txt").write_text("mine")
    refused(
        suf("datagen", "--robot", "panda", "--samples", "20", "--shard-size", "10", "--out", target),
        match="not shards of this dataset",
    )


def test_a_far_away_state_has_the_suf_of_the_same_state_at_home(tmp_path, nominal_state):
    for x in (1e15, 1e30):
        state = {**nominal_state, "q": [x, *nominal_state["q"][1:]]}
        (tmp_path / "s.json").write_text(json.dumps(state))
        r = suf("suf", "--state", tmp_path / "s.json", "--json", tmp_path / "r.json", "--overwrite")
        assert r.returncode == 0, r.stderr
        assert json.loads((tmp_path / "r.json").read_text())["rho"] == pytest.approx(43.84, abs=0.005)


def test_a_robot_with_the_registered_name_but_other_limits_is_another_robot(tmp_path):
    weak = _toml(tmp_path, "panda", torque_limits={"panda_joint1": 30.0, "panda_joint2": 30.0})
    out = tmp_path / "plan"
    r = suf(
        "plan",
        "--task",
        "arm-line",
        "--knots",
        "3",
        "--robot",
        weak,
        "--objective",
        "suf-surrogate",
        "--checkpoint",
        ROOT / "checkpoints" / "panda",
        "--out",
        out,
    )
    refused(r, match="robot spec differs in torque_limits")
    assert not out.exists()


def test_outputs_are_checked_before_any_work(tmp_path):
    afile = tmp_path / "file"
    afile.write_text("x")
    start = time.perf_counter()
    refused(suf("plan", "--task", "arm-line", "--out", afile), match="exists and is not a folder")
    refused(suf("train", "--data", tmp_path, "--out", afile), match="exists and is not a folder")
    refused(suf("suf", "--json", tmp_path), match="is a folder")
    assert time.perf_counter() - start < 60  # no solve ran first
    ck = tmp_path / "ck"
    shutil.copytree(ROOT / "checkpoints" / "panda", ck)
    refused(suf("train", "--data", tmp_path, "--out", ck), match="--overwrite")


# -- tracebacks that must be one line --------------------------------------------------------
@pytest.mark.parametrize(
    "option",
    [
        ["--knots", "2"],
        ["--knots", "1"],
        ["--knots", "0"],
        ["--knots", "-3"],
        ["--duration", "-1"],
        ["--max-iter", "0"],
    ],
)
def test_bad_plan_numbers(option, tmp_path):
    refused(suf("plan", "--task", "arm-line", *option, "--out", tmp_path / "p"))
    assert not (tmp_path / "p").exists()


@pytest.mark.parametrize(
    "fields, match",
    [
        ({"friction": "high"}, "friction must be a number"),
        ({"torque_limits": [1, 2]}, "torque_limits must be a table"),
        ({"contact_frames": "panda_link7"}, "contact_frames must be a list"),
        ({"srdf_state": "nope"}, "choices: ['default'"),
        ({"ee_frame": "nose"}, "valid choices"),
        ({"floating_base": "no"}, "floating_base must be true or false"),
    ],
)
def test_bad_toml_specs(fields, match, tmp_path):
    refused(suf("suf", "--robot", _toml(tmp_path, "bad", **fields)), match=match)


def test_an_ambiguous_frame_name_prefers_the_body_frame(tmp_path):
    spec = tmp_path / "b1z1.toml"
    spec.write_text(
        'urdf = "b1_description/urdf/b1-z1.urdf"\nfloating_base = true\nee_frame = "gripperStator"\n'
        'contact_frames = ["FL_foot", "FR_foot", "RL_foot", "RR_foot"]\n'
    )
    r = suf("robots", "--robot", spec)
    assert r.returncode == 0, r.stderr
    assert "gripperStator" in r.stdout


@pytest.mark.parametrize(
    "change",
    [
        {"mu": "abc"},
        {"q": "hello"},
        {"mu": True},
        {"tau": [True] * 18},
        {"contacts": "LF_FOOT"},
        {"q": [1.0, 2.0]},
    ],
)
def test_bad_state_files(change, tmp_path, nominal_state):
    (tmp_path / "s.json").write_text(json.dumps({**nominal_state, **change}))
    refused(suf("suf", "--state", tmp_path / "s.json"))


def test_a_frame_that_no_joint_moves(tmp_path):
    refused(suf("suf", "--frame", "universe"), match="no joint moves")


def test_contacts_on_a_robot_without_contact_frames():
    refused(suf("suf", "--robot", "panda", "--contacts", "panda_link7"), match="declares no contact frames")


def test_unbalanced_forces_are_flagged(tmp_path, nominal_state):
    state = {**nominal_state, "lam": [0.5 * x for x in nominal_state["lam"]]}
    (tmp_path / "s.json").write_text(json.dumps(state))
    r = suf("suf", "--state", tmp_path / "s.json", "--json", tmp_path / "r.json")
    assert "not in static equilibrium" in r.stdout
    assert json.loads((tmp_path / "r.json").read_text())["equilibrium_residual"] > 10


@pytest.mark.parametrize("make", ["plain_file", "text_zip", "truncated_zip", "missing"])
def test_rl_eval_on_junk(make, tmp_path):
    run = tmp_path / "run"
    if make == "plain_file":
        run.write_text("junk")
    elif make != "missing":
        shutil.copytree(ROOT / "checkpoints" / "rl-ppo-v1", run)
        zipped = (run / "model.zip").read_bytes()
        (run / "model.zip").write_bytes(b"not a zip" if make == "text_zip" else zipped[: len(zipped) // 2])
    refused(suf("rl", "eval", run, "--episodes", "1", "--quiet", "--out", tmp_path / "ev"))
    assert not (tmp_path / "ev").exists()


@pytest.mark.parametrize("steps", ["0", "-5"])
def test_rl_train_needs_steps(steps, tmp_path):
    refused(suf("rl", "train", "--timesteps", steps, "--out", tmp_path / "r"))
    assert not (tmp_path / "r").exists()


def test_a_list_manifest_and_a_non_npz_trajectory(tmp_path):
    (tmp_path / "ds").mkdir()
    (tmp_path / "ds" / "manifest.json").write_text("[1, 2]")
    refused(suf("train", "--data", tmp_path / "ds", "--out", tmp_path / "ck"), match="manifest")
    (tmp_path / "t.npz").write_bytes(b"\x80\x04junk")
    refused(suf("analyze", tmp_path / "t.npz", "--out", tmp_path / "an"), match="not an npz")
    assert not (tmp_path / "an").exists()


@pytest.mark.parametrize(
    "argv",
    [
        ["datagen", "--samples", "4", "--shard-size", "-1"],
        ["train", "--epochs", "0"],
        ["suf", "--true", "--tol", "-1"],
        ["datagen", "--samples", "-2"],
        ["bench", "suf", "--states", "0"],
    ],
)
def test_numeric_options_are_validated_at_parse_time(argv, tmp_path):
    refused(suf(*argv, *(["--out", tmp_path / "o"] if argv[0] in ("datagen", "train") else [])))
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("wait", [0.3, 3.0])  # during the imports, and during the work
def test_ctrl_c_is_one_line_and_exit_130(wait, tmp_path):
    argv = [SUF, "bench", "suf", "--states", "1000000", "--out", tmp_path / "b.md"]  # minutes of sampling
    # A background shell starts its children with SIGINT ignored; a user's terminal does not.
    proc = subprocess.Popen(argv, stderr=subprocess.PIPE, stdout=subprocess.PIPE, text=True, cwd=ROOT,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))  # fmt: skip
    try:
        time.sleep(wait)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
    assert proc.returncode == 130 and "Traceback" not in err, err[-2000:]
    assert err.strip().startswith("error: interrupted") and not (tmp_path / "b.md").exists()


def test_every_command_and_option_explains_itself():
    import argparse

    from training.cli.main import build_parser

    missing = []

    def walk(parser, path):
        for action in parser._actions:
            if isinstance(action, argparse._SubParsersAction):
                described = {c.dest: c.help for c in action._choices_actions}
                for name, sub in action.choices.items():
                    if not described.get(name):
                        missing.append(" ".join([*path, name]))
                    walk(sub, [*path, name])
            elif not isinstance(action, argparse._HelpAction) and not action.help:
                missing.append(" ".join([*path, *action.option_strings]))

    walk(build_parser(), ["suf"])
    assert not missing, missing
    text = " ".join(suf("train", "--help").stdout.split())
    assert "(default: 400)" in text and "(required)" in text


@pytest.mark.parametrize(
    "argv, match",
    [
        (["learn", "--robot", "no_such_robot"], "no_such_robot"),
        (["learn", "--robot", "panda", "--sobolev", "1"], "gradient labels"),
        (["learn", "--robot", "panda", "--members", "0"], "--members"),
        (["learn", "--robot", "panda", "--budget-min", "-3"], "--budget-min"),
        (
            [
                "plan",
                "--task",
                "arm-line",
                "--objective",
                "suf-surrogate",
                "--checkpoint",
                "checkpoints/panda",
                "--kappa",
                "-1",
            ],
            "--kappa",
        ),  # fmt: skip
        (["bench", "ablation", "--robot", "panda", "--variant", "nopath"], "LABEL=PATH"),
        (
            ["bench", "ablation", "--robot", "panda", "--variant", "a=checkpoints/panda,kappa=x"],
            "not a number",
        ),  # fmt: skip
    ],
)
def test_learn_and_its_options_refuse_bad_input(argv, match, tmp_path):
    out = tmp_path / "o"
    extra = ["--out", out, "--work", tmp_path / "w"] if argv[0] == "learn" else ["--out", out]
    refused(suf(*argv, *extra), match=match)
    assert not (tmp_path / "w" / "learn.json").exists()


def test_ctrl_c_inside_a_compiled_modules_import_is_still_one_line(monkeypatch, capsys):
    """pybind11 turns a KeyboardInterrupt during a module's initialisation into ImportError."""
    import builtins

    from training.cli import entry

    real_import = builtins.__import__

    def interrupted(name, *args, **kwargs):
        if name == "training.cli.main":
            try:
                raise KeyboardInterrupt
            except KeyboardInterrupt as exc:
                raise ImportError("initialization failed") from exc
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", interrupted)
    assert entry.run() == 130
    assert capsys.readouterr().err.strip() == entry.INTERRUPTED


@pytest.mark.parametrize("robot", ["anymal_kinova", "panda"])  # a fixed base writes "normals": []
def test_the_file_suf_suf_writes_is_a_state_it_reads(tmp_path, robot):
    """``suf suf --json`` then ``--state`` of that file: the same state and SUF (issue 28 campaign)."""
    assert suf("suf", "--robot", robot, "--json", tmp_path / "a.json").returncode == 0
    r = suf("suf", "--robot", robot, "--state", tmp_path / "a.json", "--json", tmp_path / "b.json")
    assert r.returncode == 0, r.stderr
    a, b = (json.loads((tmp_path / f"{n}.json").read_text()) for n in "ab")
    for key in ("q", "tau", "lam"):
        assert b["state"][key] == pytest.approx(a["state"][key])
    assert b["rho"] == pytest.approx(a["rho"], rel=2e-4)
    (tmp_path / "c.json").write_text(json.dumps({**a["state"], "tau_max": [1.0]}))
    refused(suf("suf", "--robot", robot, "--state", tmp_path / "c.json"), match="unknown keys ['tau_max']")


def test_a_json_output_never_replaces_a_file_unasked_nor_lands_inside_another_output(tmp_path):
    keep = tmp_path / "keep.txt"
    keep.write_text("mine")
    for argv in (["suf"], ["info"]):
        refused(suf(*argv, "--json", keep), match="already exists; pass --overwrite")
    assert keep.read_text() == "mine"
    assert suf("suf", "--json", keep, "--overwrite").returncode == 0
    assert json.loads(keep.read_text())["rho"] > 0
    plan = tmp_path / "plan"
    plan.mkdir()
    (plan / "summary.json").write_text("{}")
    for name in ("summary.json", "new.json"):  # the plan's own file, or a new one beside it
        refused(suf("suf", "--json", plan / name, "--overwrite"), match="is inside")
    assert (plan / "summary.json").read_text() == "{}" and not (plan / "new.json").exists()


def test_a_closed_pipe_on_standard_output_is_not_a_traceback():
    """``suf … | head -1``: the reader leaves early; suf stops quietly (141, as a filter on SIGPIPE)."""
    p = subprocess.Popen([SUF, "suf"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)
    p.stdout.close()  # the reader is gone before suf writes a line
    err = p.stderr.read()
    assert p.wait(timeout=300) in (0, 141) and "Traceback" not in err and "BrokenPipe" not in err, err
