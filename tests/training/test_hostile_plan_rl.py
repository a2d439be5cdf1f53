"""Hostile use of ``suf plan``, ``suf analyze``, robot specs, state and trajectory files and ``suf rl``
through the installed ``suf`` (issue 28 §3): one ``error:`` line, the documented exit code, and no
lost or half-written output folder. Each case is a subprocess, as a user runs it."""

import hashlib
import json
import os
import pty
import re
import select
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from cli_subprocess import ROOT, SUF, ok, refused, suf

pytestmark = pytest.mark.slow  # one subprocess per case: `make test` runs them, `make test-fast` does not
QUICK_PLAN = ("plan", "--task", "arm-line", "--knots", "4")


def digest(folder: Path) -> dict[str, str]:
    """Every file under a folder and its SHA-256."""
    files = sorted(p for p in folder.rglob("*") if p.is_file())
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest() for p in files}


def leftovers(folder: Path) -> list[str]:
    """Staging or old copies of ``folder`` left beside it."""
    return [p.name for p in folder.parent.iterdir() if p.name.startswith(f".{folder.name}.")
            and not p.name.endswith(".suf-lock")]  # fmt: skip


@pytest.fixture(scope="module")
def html_plan(tmp_path_factory):
    """A small plan folder with every file, HTML included."""
    out = tmp_path_factory.mktemp("reused") / "plan"
    ok(suf(*QUICK_PLAN, "--out", out))
    assert {"trajectory.npz", "summary.json", "suf.png", "animation.html"} <= set(os.listdir(out))
    return out


# -- item 1: a reused --out -------------------------------------------------------------------
def test_a_reused_plan_out_is_refused_before_planning_without_overwrite(html_plan):
    before = digest(html_plan)
    r = suf(*QUICK_PLAN, "--no-html", "--out", html_plan)
    refused(r, match="pass --overwrite")
    assert "knots" not in r.stdout  # refused before any solve: no table printed
    assert digest(html_plan) == before


def test_overwrite_replaces_a_plan_folder_whole(html_plan, tmp_path):
    out = tmp_path / "plan"
    shutil.copytree(html_plan, out)
    r = ok(suf(*QUICK_PLAN, "--no-html", "--overwrite", "--out", out))
    assert sorted(os.listdir(out)) == ["suf.png", "summary.json", "trajectory.npz"]  # no stale animation.html
    assert str(out / "summary.json") in r.stdout and "staging" not in r.stdout
    assert not leftovers(out)


def test_a_folder_of_something_else_is_never_replaced_by_a_plan(tmp_path):
    out = tmp_path / "notes"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    refused(suf(*QUICK_PLAN, "--overwrite", "--out", out), match="does not hold a plan")
    assert os.listdir(out) == ["notes.txt"]


def test_a_reused_analysis_out_is_refused_without_overwrite_and_replaced_whole_with_it(html_plan, tmp_path):
    out = tmp_path / "analysis"
    ok(suf("analyze", html_plan, "--out", out))
    before = digest(out)
    refused(suf("analyze", html_plan, "--out", out), match="pass --overwrite")
    assert digest(out) == before
    ok(suf("analyze", html_plan, "--overwrite", "--out", out))
    assert "analysis.json" in os.listdir(out) and not leftovers(out)
    into_plan = suf("analyze", html_plan, "--overwrite", "--out", html_plan)
    refused(into_plan, match="does not hold a robustness analysis")


# -- item 4: Ctrl-C inside IPOPT ----------------------------------------------------------------
ITERATION = re.compile(rb"^\s*\d+r?\s+[-+]?\d\.\d+e[+-]\d+\s", re.MULTILINE)
SLOW_PLAN = ("plan", "--task", "pick-place", "--knots", "11", "--objective", "suf-exact", "--no-html",
             "--ipopt-print-level", "5")  # fmt: skip


def _as_a_shell_starts_it():
    """Ctrl-C at its default in the child, whatever earlier tests left in this process (mask, disposition)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})


def interrupt_in_ipopt(argv, solves_before=2, iterations=2, timeout=300):
    """Run ``suf`` on a terminal (IPOPT prints line by line) and Ctrl-C it inside an IPOPT solve.

    The signal goes once ``solves_before`` solves have ended and the next has printed
    ``iterations`` iteration lines: IPOPT is running, whatever the machine's speed.
    """
    master, slave = pty.openpty()
    p = subprocess.Popen([SUF, *map(str, argv)], stdout=slave, stderr=subprocess.PIPE, cwd=ROOT,
                         preexec_fn=_as_a_shell_starts_it)  # fmt: skip
    os.close(slave)
    chunks: list[bytes] = []

    def drain():
        while True:
            ready, _, _ = select.select([master], [], [], 0.5)
            try:
                chunk = os.read(master, 65536) if ready else b""
            except OSError:
                return
            if ready and not chunk:
                return
            chunks.append(chunk)

    reader = threading.Thread(target=drain, daemon=True)
    reader.start()
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and p.poll() is None:
        text = b"".join(chunks)
        parts = text.split(b"EXIT:")
        if len(parts) > solves_before and len(ITERATION.findall(parts[solves_before])) >= iterations:
            break
        time.sleep(0.05)
    assert p.poll() is None, "the plan ended before it could be interrupted"
    p.send_signal(signal.SIGINT)
    err = p.communicate(timeout=120)[1].decode()
    reader.join(timeout=5)
    os.close(master)
    return subprocess.CompletedProcess(p.args, p.returncode, b"".join(chunks).decode(errors="replace"), err)


def test_ctrl_c_inside_ipopt_exits_130_and_creates_no_out(tmp_path):
    out = tmp_path / "plan"
    refused(interrupt_in_ipopt([*SLOW_PLAN, "--out", out]), code=130, match="interrupted")
    assert not out.exists() and not leftovers(out)


def test_ctrl_c_inside_ipopt_leaves_a_reused_out_as_it_was(html_plan, tmp_path):
    out = tmp_path / "plan"
    shutil.copytree(html_plan, out)
    before = digest(out)
    refused(interrupt_in_ipopt([*SLOW_PLAN, "--overwrite", "--out", out]), code=130, match="interrupted")
    assert digest(out) == before and not leftovers(out)


# -- item 5: robot specs ----------------------------------------------------------------------
PANDA = {
    "urdf": "panda_description/urdf/panda.urdf",
    "floating_base": False,
    "ee_frame": "panda_hand_tcp",
    "srdf": "panda_description/srdf/panda.srdf",
    "srdf_state": "default",
    "locked_joints": ["panda_finger_joint1", "panda_finger_joint2"],
}
ANYMAL = {
    "urdf": "anymal_b_simple_description/robots/anymal-kinova.urdf",
    "floating_base": True,
    "contact_frames": ["LF_FOOT", "LH_FOOT", "RF_FOOT", "RH_FOOT"],
    "ee_frame": "j2s6s200_end_effector",
    "srdf": "anymal_b_simple_description/srdf/anymal-kinova.srdf",
    "srdf_state": "standing_with_arm_up",
}


def toml_value(v):
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, list):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{k} = {toml_value(x)}" for k, x in v.items()) + " }"
    return repr(v)  # inf and nan are TOML floats


def spec_file(tmp_path, name, base, **fields):
    path = tmp_path / f"{name}.toml"
    path.write_text("".join(f"{k} = {toml_value(v)}\n" for k, v in {"name": name, **base, **fields}.items()))
    return path


@pytest.mark.parametrize(
    "base, fields, match",
    [
        (PANDA, {"base_pose": [0.0, 0.0, 0.5, 0.0, 0.0, 0.0, 1.0]}, "base_pose is for a floating base only"),
        (ANYMAL, {"locked_joints": ["root_joint"]}, "floating base cannot be locked"),
        (PANDA, {"payload": {"mass": float("inf")}}, "payload mass must be a number > 0 kg (finite)"),
        (PANDA, {"payload": {"mass": float("nan")}}, "payload mass must be a number > 0 kg (finite)"),
        (PANDA, {"payload": {"mass": 1.0, "offset": [0.0, 0.0, float("inf")]}}, "payload offset"),
        (PANDA, {"payload": {"mass": 1.0, "radius": float("inf")}}, "payload radius and length"),
        (PANDA, {"payload": {"mass": 1e300, "length": 1e200}}, "no finite inertia"),
        (PANDA, {"friction": float("inf")}, "friction must be a number in (0, 10000]"),
        (PANDA, {"friction": float("nan")}, "friction must be a number in (0, 10000]"),
        (PANDA, {"torque_limits": {"panda_joint1": float("inf")}}, "torque_limits must be numbers in"),
        (PANDA, {"torque_limits": {"panda_joint1": -5.0}}, "torque_limits must be numbers in"),
        (PANDA, {"nominal": {"panda_joint1": float("nan")}}, "nominal joint values must be finite"),
        (PANDA, {"nominal": {"panda_joint1": 100.0}}, "outside its position limits"),
        (ANYMAL, {"base_pose": [0.0, 0.0, float("inf"), 0.0, 0.0, 0.0, 1.0]}, "7 finite numbers"),
        (ANYMAL, {"base_pose": [0.0, 0.0, 0.5, 0.0, 0.0, 0.0, 0.0]}, "quaternion"),
        (PANDA, {"locked_joints": ["panda_finger_joint1"] * 2}, "names a frame or joint twice"),
        (ANYMAL, {"contact_frames": ["LF_FOOT", "LF_FOOT", "RF_FOOT"]}, "names a frame or joint twice"),
        (PANDA, {"locked_joints": [f"panda_joint{i}" for i in range(1, 8)] + PANDA["locked_joints"]},
         "leave no actuated joint"),
        (PANDA, {"locked_joints": ["universe"]}, "the world, not a joint"),
        (ANYMAL, {"torque_limits": {"root_joint": 5.0}}, "not an actuated joint"),
    ],
)  # fmt: skip
def test_a_bad_robot_spec_is_refused_at_load_in_one_line(tmp_path, base, fields, match):
    spec = spec_file(tmp_path, "bad", base, **fields)
    refused(suf("robots", "--robot", spec), match=match)
    refused(suf("suf", "--robot", spec), match=match)


def test_a_good_floating_base_pose_is_still_accepted(tmp_path):
    spec = spec_file(tmp_path, "posed", ANYMAL, base_pose=[0.0, 0.0, 0.47, 0.0, 0.0, 0.0, 1.0])
    ok(suf("robots", "--robot", spec))


# -- item 7: state and trajectory files, parser bounds -----------------------------------------
def test_a_binary_state_file_is_one_error_line(tmp_path):
    state = tmp_path / "state.json"
    state.write_bytes(bytes(range(256)) * 4)
    refused(suf("suf", "--state", state), match="cannot read state file")


@pytest.mark.parametrize(
    "text, match",
    [("[" * 100_000 + "]" * 100_000, "cannot read state file"),
     ('{"q": [' + ", ".join(["1e400"] * 25) + "]}", "q has non-finite entries")],
)  # fmt: skip
def test_a_deeply_nested_or_infinite_state_file_is_one_error_line(tmp_path, text, match):
    state = tmp_path / "state.json"
    state.write_text(text)
    refused(suf("suf", "--state", state), match=match)


@pytest.mark.parametrize(
    "key, value, match",
    [
        ("mu", np.array("abc"), "mu must be one finite number > 0"),
        ("mu", np.array("0.7"), "mu must be one finite number > 0"),
        ("mu", np.array([0.7, 0.7]), "mu must be one finite number > 0"),
        ("mu", np.array(np.nan), "mu must be one finite number > 0"),
        ("step", np.array(-0.1), "step must be one finite number > 0"),
        ("q", np.array("q"), "q must be a 2-D array of numbers"),
        ("q", np.zeros(3), "q must be a 2-D array of numbers"),
        ("tau", "nan", "tau holds non-finite values"),
        ("contacts", np.array([1.0, 2.0]), "contacts must be a list of frame names"),
        ("stance", "2", "stance must hold 0 (swinging) or 1"),
    ],
)  # fmt: skip
def test_a_trajectory_with_a_bad_field_is_one_error_line(html_plan, tmp_path, key, value, match):
    npz = dict(np.load(html_plan / "trajectory.npz"))
    if isinstance(value, str) and value == "nan":
        value = np.full_like(npz[key], np.nan)
    elif isinstance(value, str) and value == "2":  # one contact column (panda has none) holding a 2
        value = np.full((npz[key].shape[0], 1), 2, np.int8)
    npz[key] = value
    bad = tmp_path / "trajectory.npz"
    np.savez(bad, **npz)
    refused(suf("analyze", bad, "--out", tmp_path / "a"), match=match)
    assert not (tmp_path / "a").exists()


@pytest.mark.parametrize(
    "option", [["--duration", "inf"], ["--duration", "nan"], ["--ipopt-print-level", "13"],
               ["--ipopt-print-level", "4294967296"], ["--ipopt-print-level", "-1"]],
)  # fmt: skip
def test_plan_refuses_an_out_of_range_option_in_the_parser(tmp_path, option):
    refused(suf(*QUICK_PLAN, *option, "--out", tmp_path / "p"), match=option[0])
    assert not (tmp_path / "p").exists()


# -- item 6: a surrogate is judged against its own target ------------------------------------------
def test_a_best_checkpoints_error_is_against_rho_best_not_the_affine_suf(tmp_path):
    from trajopt.model.robots import RobotSpec, load_robot
    from trajopt.suf.best_forces import best_force_suf
    from trajopt.transcription.trajectory import Trajectory

    out = tmp_path / "plan"
    r = ok(suf("plan", "--task", "pick-place", "--knots", "5", "--objective", "suf-surrogate", "--checkpoint",
               "checkpoints/anymal_kinova-best", "--no-html", "--out", out))  # fmt: skip
    summary = json.loads((out / "summary.json").read_text())
    traj = Trajectory.from_npz(out)
    robot = load_robot(RobotSpec.from_dict(traj.robot_spec))
    rho_best = [best_force_suf(robot, s.q, s.contacts, s.mu, s.normals).rho for s in traj.states(robot)]
    judged = summary["surrogate"]
    assert judged["target"] == "best"
    # Clarabel certifies ρ_best to about 1e-6 relative: 1e-3 N is far inside any other label's distance
    assert judged["label_mean"] == pytest.approx(np.mean(rho_best), abs=1e-3)
    assert judged["error_mean"] == pytest.approx(judged["prediction_mean"] - np.mean(rho_best), abs=1e-3)
    assert abs(np.mean(rho_best) - summary["suf"]["mean"]) > 1.0  # the affine SUF is another number here
    # the gain line and the below-warm-start check compare ρ_best too, not the affine SUF
    line = next(x for x in r.stdout.splitlines() if "exact ρ_best mean along the trajectory" in x)
    assert f"{np.mean(rho_best):.2f} N vs" in line


# -- items 2 and 3: suf rl ----------------------------------------------------------------------
RUN = ROOT / "checkpoints" / "rl-ppo-v1"


@pytest.fixture
def run_copy(tmp_path):
    copy = tmp_path / "run"
    shutil.copytree(RUN, copy)
    return copy


def test_a_second_rl_eval_into_one_run_is_refused_at_once(run_copy):
    holder = subprocess.Popen([sys.executable, "-c", (
        "import time; from surrogate.files import exclusive\n"
        f"with exclusive({str(run_copy)!r}):\n    print('held', flush=True); time.sleep(60)")],
        stdout=subprocess.PIPE, text=True)  # fmt: skip
    try:
        assert holder.stdout.readline().strip() == "held"
        before = digest(run_copy)
        refused(suf("rl", "eval", run_copy, "--episodes", "1", "--quiet", "--overwrite"),
                match="being written by another suf process")  # fmt: skip
        assert digest(run_copy) == before
    finally:
        holder.kill()
        holder.wait()


def test_rl_eval_refuses_to_replace_an_evaluation_without_overwrite(run_copy, tmp_path):
    before = digest(run_copy)
    refused(suf("rl", "eval", run_copy, "--episodes", "1", "--quiet"), match="already holds an evaluation")
    assert digest(run_copy) == before
    other = tmp_path / "ev"
    other.mkdir()
    (other / "eval.json").write_text("{}")
    refused(suf("rl", "eval", run_copy, "--episodes", "1", "--quiet", "--out", other), match="--overwrite")
    assert (other / "eval.json").read_text() == "{}"


@pytest.fixture
def unwritable(run_copy):
    """The run folder without its evaluation, made unwritable (immutable for root, who ignores modes)."""
    for name in ("eval.md", "eval.json"):
        (run_copy / name).unlink()
    if os.geteuid() == 0:
        if subprocess.run(["chattr", "+i", str(run_copy)], capture_output=True).returncode != 0:
            pytest.skip("root, and chattr +i is not available on this file system")
        yield run_copy
        subprocess.run(["chattr", "-i", str(run_copy)], check=True)
    else:
        run_copy.chmod(0o555)
        yield run_copy
        run_copy.chmod(0o755)


def test_rl_eval_into_an_unwritable_run_folder_is_refused_before_the_evaluation(unwritable):
    r = suf("rl", "eval", unwritable, "--episodes", "1", "--quiet")
    refused(r, match="cannot write into")
    assert "episodes" not in r.stdout  # nothing was evaluated


def test_rl_curves_writes_the_png_it_prints_and_refuses_another_name(tmp_path):
    refused(suf("rl", "curves", RUN, "--out", tmp_path / "curves"), match="must be a .png file name")
    refused(suf("rl", "curves", RUN, "--out", tmp_path / "curves.pdf"), match="must be a .png file name")
    assert not list(tmp_path.iterdir())
    r = ok(suf("rl", "curves", RUN, "--out", tmp_path / "curves.png"))
    written = r.stdout.split("written: ")[1].strip().split(" and ")
    assert written == [str(tmp_path / "curves.png"), str(tmp_path / "curves.csv")]
    assert sorted(os.listdir(tmp_path)) == ["curves.csv", "curves.png"]


def test_rl_curves_of_a_folder_without_episodes_is_one_error_line(tmp_path):
    empty = tmp_path / "empty"
    empty.mkdir()
    refused(suf("rl", "curves", empty, "--out", tmp_path / "c.png"), match="not a run folder")
    shutil.copy(RUN / "run.json", empty / "run.json")
    refused(suf("rl", "curves", empty, "--out", tmp_path / "c.png"), match="has no monitored episodes")
    (empty / "monitor").mkdir()
    (empty / "monitor" / "env0.monitor.csv").write_bytes(bytes(range(256)))
    refused(suf("rl", "curves", empty, "--out", tmp_path / "c.png"))
    assert not (tmp_path / "c.png").exists()


def test_rl_train_refuses_a_checkpoint_of_another_robot_before_its_workers(tmp_path):
    out = tmp_path / "run"
    argv = ["rl", "train", "--reward", "best-surrogate", "--checkpoint", "checkpoints/panda", "--envs", "2",
            "--timesteps", "100"]  # fmt: skip
    r = suf(*argv, "--quiet", "--out", out)
    refused(r, match="does not match")
    assert not out.exists() and not leftovers(out)
    ignored = suf("rl", "train", "--checkpoint", "checkpoints/panda", "--out", out)
    refused(ignored, match="--checkpoint is not used")
    assert not out.exists()


def test_rl_train_refuses_a_reused_out_and_too_few_steps_and_replaces_a_run_whole(run_copy, tmp_path):
    before = digest(run_copy)
    refused(suf("rl", "train", "--timesteps", "50", "--envs", "1", "--quiet", "--out", run_copy),
            match="pass --overwrite")  # fmt: skip
    assert digest(run_copy) == before
    out = tmp_path / "short"
    refused(suf("rl", "train", "--algo", "SAC", "--timesteps", "10", "--envs", "1", "--quiet", "--out", out),
            match="--timesteps must be >= 25")  # fmt: skip
    assert not out.exists()
    ok(suf("rl", "train", "--timesteps", "50", "--envs", "1", "--quiet", "--overwrite", "--out", run_copy))
    names = set(os.listdir(run_copy))
    assert {"model.zip", "run.json", "learning_curve.png", "card.md"} <= names
    assert not names & {"eval.md", "eval.json"}  # the old run's evaluation went with it
    assert os.listdir(run_copy / "monitor") == ["env0.monitor.csv"] and not leftovers(run_copy)
