"""Hostile use of ``suf datagen`` and of dataset folders (issue 28): two writers, Ctrl-C and ``kill -9``
with workers, a killed worker, an edited spec, an interrupted worker run resumed, an ``--out``
inside a dataset or over a foreign folder, unbounded sizes, the largest seed, and a file given
as a dataset.

Each case runs the installed ``suf`` in a subprocess, as a user does. The process cases wait
for a state (a manifest on disk, workers started) rather than for a time; their time limits
are generous, far below what the defects took (minutes of shards after a Ctrl-C, workers
that never exit).
"""

import json
import os
import shutil
import signal
import subprocess
import time
from pathlib import Path

import pytest
from cli_subprocess import ROOT, SUF, refused, suf

from datagen.storage import read_dataset, read_manifest
from surrogate.errors import CorruptDataset
from surrogate.files import exclusive

pytestmark = pytest.mark.slow  # one subprocess per case: `make test` runs them, `make test-fast` does not
LOCKED = "is being written by another suf process"
LONG = ["--robot", "anymal_kinova", "--samples", "20000", "--shard-size", "50"]
"""A run of minutes (400 shards): it is still working whenever a case stops it."""


def datagen(out, *extra, robot="panda", samples=4, shard=2, workers=1):
    argv = ["datagen", "--robot", robot, "--samples", samples, "--shard-size", shard, "--workers", workers]
    return suf(*argv, "--quiet", *extra, "--out", out)


def start(*argv, group=False):
    """``suf ARGV`` in the background, Ctrl-C delivered as in a terminal (a background shell ignores it)."""
    return subprocess.Popen([SUF, *map(str, argv)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            cwd=ROOT, start_new_session=group,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))  # fmt: skip


def wait_for(condition, what, timeout=120):
    end = time.monotonic() + timeout
    while not condition():
        assert time.monotonic() < end, f"timed out waiting for {what}"
        time.sleep(0.05)


def _stat(pid) -> list[str] | None:
    """Fields of ``/proc/PID/stat`` after the command name (state, ppid, ...); None if gone."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return None


def workers_of(pid) -> list[tuple[int, str]]:
    """``(pid, start time)`` of the pool workers of process ``pid`` (not the resource tracker)."""
    found = []
    for d in Path("/proc").iterdir():
        fields = _stat(d.name) if d.name.isdigit() else None
        if fields and int(fields[1]) == pid:
            try:
                if b"resource_tracker" not in (d / "cmdline").read_bytes():
                    found.append((int(d.name), fields[19]))
            except OSError:
                pass
    return found


def alive(worker) -> bool:
    """The process is running (not gone, not a zombie, and not a new process with a reused pid)."""
    fields = _stat(worker[0])
    return fields is not None and fields[0] != "Z" and fields[19] == worker[1]


def kill_all(proc, workers):
    proc.kill()
    for pid, _ in workers:
        try:
            os.kill(pid, signal.SIGKILL)
        except OSError:
            pass
    proc.communicate()


needs_proc = pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads workers from /proc")


# -- two writers ----------------------------------------------------------------------------
def test_a_second_writer_is_refused_while_a_run_holds_the_folder(tmp_path):
    out = tmp_path / "ds"
    with exclusive(out):
        refused(datagen(out), match=LOCKED)
        refused(datagen(out, "--seed", 5), match=LOCKED)
    assert not out.exists()
    assert datagen(out).returncode == 0


def test_two_datagen_runs_into_one_folder(tmp_path):
    out = tmp_path / "ds"
    argv = ["datagen", "--robot", "anymal_kinova", "--samples", 600, "--shard-size", 30, "--workers", 1,
            "--quiet", "--out", out]  # fmt: skip
    first = start(*argv)
    try:
        wait_for(lambda: (out / "manifest.json").exists() or first.poll() is not None, "the first run")
        first.send_signal(signal.SIGSTOP)  # paused, it still holds the folder: no race with its end
        refused(suf(*argv), match=LOCKED)
        refused(suf(*argv[:-2], "--seed", 9, "--out", out), match=LOCKED)
        first.send_signal(signal.SIGCONT)
        _, err = first.communicate(timeout=600)
    finally:
        first.kill()
    assert first.returncode == 0, err[-2000:]
    table, manifest = read_dataset(out, verify=True)  # every shard's SHA-256 is the manifest's
    assert manifest["complete"] and table.num_rows == 600 and len(manifest["shards"]) == 20
    assert set(table.column("seed").to_pylist()) == {0}


# -- Ctrl-C and kill -9 with workers ----------------------------------------------------------
@needs_proc
@pytest.mark.parametrize("group", [False, True], ids=["parent", "terminal"])
def test_ctrl_c_stops_the_workers_at_once(group, tmp_path):
    """``terminal``: the whole process group gets SIGINT, as from a terminal's Ctrl-C."""
    out = tmp_path / "ds"
    proc, workers = start("datagen", *LONG, "--workers", 2, "--quiet", "--out", out, group=group), []
    try:
        wait_for(lambda: len(workers_of(proc.pid)) == 2 or proc.poll() is not None, "two workers")
        workers = workers_of(proc.pid)
        wait_for(lambda: (out / "manifest.json").exists(), "the manifest")
        if group:
            os.killpg(proc.pid, signal.SIGINT)
        else:
            proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=30)
        assert proc.returncode == 130, err[-2000:]
        lines = err.strip().splitlines()  # no traceback of a worker either
        assert len(lines) == 1 and lines[0].startswith("error: interrupted"), err[-2000:]
        wait_for(lambda: not any(alive(w) for w in workers), "the workers to exit", timeout=10)
        assert not read_manifest(out)["complete"]
    finally:
        kill_all(proc, workers)


@needs_proc
def test_workers_die_with_their_parent(tmp_path):
    out = tmp_path / "ds"
    proc, workers = start("datagen", *LONG, "--workers", 2, "--quiet", "--out", out), []
    try:
        wait_for(lambda: len(workers_of(proc.pid)) == 2 or proc.poll() is not None, "two workers")
        workers = workers_of(proc.pid)
        assert len(workers) == 2 and all(alive(w) for w in workers)
        proc.kill()
        proc.communicate(timeout=30)
        wait_for(lambda: not any(alive(w) for w in workers), "the orphaned workers to exit", timeout=15)
    finally:
        kill_all(proc, workers)
    # The kernel released the dead run's lock: the folder is refused for what it holds, not as busy.
    refused(datagen(out, robot="anymal_kinova"), match="another configuration (it differs in")


@needs_proc
def test_a_killed_worker_is_one_line_and_stops_the_others(tmp_path):
    out = tmp_path / "ds"
    proc, workers = start("datagen", *LONG, "--workers", 2, "--quiet", "--out", out), []
    try:
        wait_for(lambda: len(workers_of(proc.pid)) == 2 or proc.poll() is not None, "two workers")
        workers = workers_of(proc.pid)
        os.kill(workers[0][0], signal.SIGKILL)  # as the kernel's out-of-memory killer would
        stdout, stderr = proc.communicate(timeout=60)
        refused(
            subprocess.CompletedProcess(proc.args, proc.returncode, stdout, stderr),
            match="worker process died",
        )
        wait_for(lambda: not any(alive(w) for w in workers), "the other worker to exit", timeout=10)
    finally:
        kill_all(proc, workers)


# -- resume -----------------------------------------------------------------------------------
COUNTED = ("rows", "suf_status", "sampler_rejections", "plan_status")


def _counts(folder):
    counts = read_manifest(folder)["counts"]
    return {k: counts[k] for k in COUNTED}


def test_a_resumed_worker_run_counts_what_a_straight_run_counts(tmp_path):
    argv = ["--robot", "anymal_kinova", "--samples", 300, "--shard-size", 20, "--seed", 3]
    straight = tmp_path / "straight"
    assert suf("datagen", *argv, "--workers", 1, "--quiet", "--out", straight).returncode == 0
    expected = _counts(straight)
    assert sum(expected["sampler_rejections"].values()) > 0  # the counts this case is about

    # Shards on disk that the manifest does not list: what a killed parent leaves of its workers.
    adopted = tmp_path / "adopted"
    shutil.copytree(straight, adopted)
    manifest = json.loads((adopted / "manifest.json").read_text())
    manifest.update(complete=False, shards=manifest["shards"][:2])
    del manifest["counts"]
    (adopted / "manifest.json").write_text(json.dumps(manifest))
    assert suf("datagen", *argv, "--workers", 2, "--quiet", "--out", adopted).returncode == 0
    assert _counts(adopted) == expected

    interrupted = tmp_path / "interrupted"
    proc = start("datagen", *argv, "--workers", 2, "--quiet", "--out", interrupted)
    try:
        wait_for(lambda: proc.poll() is not None or (interrupted / "manifest.json").exists()
                 and read_manifest(interrupted)["shards"], "a first shard")  # fmt: skip
        proc.send_signal(signal.SIGINT)
        proc.communicate(timeout=60)
    finally:
        proc.kill()
    assert proc.returncode in (0, 130)  # 0: it finished first; the resumed counts must agree either way
    assert suf("datagen", *argv, "--workers", 2, "--quiet", "--out", interrupted).returncode == 0
    assert _counts(interrupted) == expected


def _panda_spec(path, **extra):
    fields = {
        "name": "panda",
        "urdf": "panda_description/urdf/panda.urdf",
        "floating_base": False,
        "ee_frame": "panda_hand_tcp",
        "srdf": "panda_description/srdf/panda.srdf",
        "srdf_state": "default",
        "locked_joints": ["panda_finger_joint1", "panda_finger_joint2"],
        **extra,
    }
    lines = [f"{k} = {json.dumps(v)}" for k, v in fields.items() if not isinstance(v, dict)]
    lines += [f"[{k}]\n" + "".join(f"{a} = {b!r}\n" for a, b in v.items()) for k, v in fields.items()
              if isinstance(v, dict)]  # fmt: skip
    path.write_text("\n".join(lines) + "\n")
    return path


def test_an_edited_spec_is_another_robot_on_resume(tmp_path):
    spec, out = _panda_spec(tmp_path / "arm.toml"), tmp_path / "ds"
    assert datagen(out, robot=spec).returncode == 0
    before = (out / "manifest.json").read_text()
    assert datagen(out, robot=spec).returncode == 0  # the same robot: a complete dataset, checked
    _panda_spec(spec, torque_limits={"panda_joint1": 50.0})
    line = refused(datagen(out, robot=spec), match="labelled with another panda")
    assert "torque_limits" in line
    assert json.loads((out / "manifest.json").read_text())["robot_spec"] == json.loads(before)["robot_spec"]
    read_dataset(out)


# -- where --out may be -----------------------------------------------------------------------
def test_out_inside_a_dataset_or_over_a_foreign_folder_is_refused(tmp_path):
    ds = tmp_path / "ds"
    assert datagen(ds).returncode == 0
    listing, manifest = sorted(ds.rglob("*")), (ds / "manifest.json").read_text()
    checkpoint = tmp_path / "checkpoint"
    shutil.copytree(ROOT / "checkpoints" / "panda", checkpoint)
    notes = tmp_path / "notes"
    notes.mkdir()
    (notes / "todo.txt").write_text("mine")
    for out, match in [
        (ds / "data", "inside the dataset"),
        (ds / "data" / "more", "inside the dataset"),
        (ds / "other", "inside the dataset"),
        (checkpoint, "holds no dataset"),
        (notes, "holds no dataset"),
        (ds / "manifest.json", "not a folder"),
    ]:
        refused(datagen(out), match=match)
    assert sorted(ds.rglob("*")) == listing and (ds / "manifest.json").read_text() == manifest
    assert (notes / "todo.txt").read_text() == "mine" and sorted(os.listdir(notes)) == ["todo.txt"]
    assert read_dataset(ds)[0].num_rows == 4
    assert datagen(ds).returncode == 0  # its own dataset: resumed (complete, checked)


# -- sizes and seeds --------------------------------------------------------------------------
@pytest.mark.parametrize(
    "argv, match",
    [
        (["--samples", 10**12], "--samples"),
        (["--samples", 10**8], "shards"),  # 400000 shards of the default 250
        (["--samples", 4, "--gradients", 10**8], "--gradients"),
        (["--samples", 4, "--shard-size", 10**9], "--shard-size"),
        (["--samples", 4, "--source", "plans", "--shard-size", 5000], "shard size"),
        (["--samples", 4, "--workers", 10**6], "--workers"),
        (["--samples", 4, "--source", "plans", "--max-iter", 10**10], "--max-iter"),
        (["--samples", 4, "--seed", 10**23], "--seed"),
        (["--samples", 4, "--label", "cone", "--cone-axis", "inf", "0", "0"], "--cone-axis"),
        (["--samples", 4, "--label", "cone", "--cone-faces", 10**8], "--cone-faces"),
    ],
)
def test_sizes_are_bounded_before_any_work(argv, match, tmp_path):
    refused(suf("datagen", "--robot", "panda", *argv, "--out", tmp_path / "o", timeout=60), match=match)
    assert not (tmp_path / "o").exists()


def test_the_largest_seed_names_every_row(tmp_path):
    out = tmp_path / "ds"
    assert datagen(out, "--seed", 2**32 - 1, samples=6, shard=2).returncode == 0
    table, manifest = read_dataset(out)
    assert table.column("seed").to_pylist() == [2**32 - 1] * 6 and manifest["config"]["seed"] == 2**32 - 1
    assert len(set(table.column("instance_id").to_pylist())) == 6


# -- a file is not a dataset ------------------------------------------------------------------
def test_a_file_given_as_a_dataset_is_one_line(tmp_path):
    ds = tmp_path / "ds"
    assert datagen(ds).returncode == 0
    file = ds / "manifest.json"
    with pytest.raises(CorruptDataset, match="is a file, not a dataset folder"):
        read_dataset(file)
    refused(
        suf("bench", "gap", "--data", file, "--out", tmp_path / "gap.md"), match="is a file, not a dataset"
    )
    refused(suf("bench", "gap", "--data", ds / "none", "--out", tmp_path / "gap.md"), match="does not exist")
    refused(suf("datagen", "--source", "dataset", "--from", file, "--out", tmp_path / "re"),
            match="is a file, not a dataset")  # fmt: skip
    assert not (tmp_path / "gap.md").exists() and not (tmp_path / "re").exists()


def test_datagen_out_inside_a_plan_or_checkpoint_is_refused(tmp_path):
    plan = tmp_path / "plan"
    plan.mkdir()
    (plan / "summary.json").write_text("{}")
    for holder in (plan, ROOT / "checkpoints" / "panda"):
        r = suf("datagen", "--robot", "panda", "--samples", "2", "--out", holder / "ds")
        refused(r, match="is inside")
        assert not (holder / "ds").exists()
