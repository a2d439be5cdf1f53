"""Output folders: one writer at a time, written whole or not at all (surrogate/files.py, DESIGN §8)."""

import subprocess
import sys

import pytest

from surrogate.errors import InvalidConfig
from surrogate.files import exclusive, lock_path, staged_folder


def _is_plan(path):
    return (path / "plan.txt").exists()


def test_a_staged_folder_replaces_the_old_one_whole(tmp_path):
    out = tmp_path / "run"
    with staged_folder(out, "plan", _is_plan) as stage:
        (stage / "plan.txt").write_text("1")
        (stage / "extra.html").write_text("old view")
    with staged_folder(out, "plan", _is_plan, overwrite=True) as stage:
        (stage / "plan.txt").write_text("2")
    assert sorted(p.name for p in out.iterdir()) == ["plan.txt"] and (out / "plan.txt").read_text() == "2"


def test_an_interrupted_run_leaves_the_old_folder_untouched(tmp_path):
    out = tmp_path / "run"
    out.mkdir()
    (out / "plan.txt").write_text("old")
    with pytest.raises(KeyboardInterrupt), staged_folder(out, "plan", _is_plan, overwrite=True) as stage:
        (stage / "plan.txt").write_text("half")
        raise KeyboardInterrupt
    assert [p.name for p in out.iterdir()] == ["plan.txt"] and (out / "plan.txt").read_text() == "old"
    assert [p.name for p in tmp_path.iterdir() if not p.name.endswith(".suf-lock")] == ["run"]


def test_a_folder_of_another_kind_is_never_replaced(tmp_path):
    out = tmp_path / "dataset"
    out.mkdir()
    (out / "manifest.json").write_text("{}")
    for overwrite in (False, True):
        with pytest.raises(InvalidConfig, match="does not hold a plan"), staged_folder(out, "plan", _is_plan,
                                                                                       overwrite=overwrite):
            pass  # fmt: skip
    plan = tmp_path / "plan"
    plan.mkdir()
    (plan / "plan.txt").write_text("1")
    with pytest.raises(InvalidConfig, match="--overwrite"), staged_folder(plan, "plan", _is_plan):
        pass
    assert (out / "manifest.json").exists()


def test_a_second_writer_is_refused_at_once_and_the_lock_dies_with_its_process(tmp_path):
    out = tmp_path / "data"
    holder = subprocess.Popen([sys.executable, "-c", (
        "import sys, time; from surrogate.files import exclusive\n"
        f"with exclusive({str(out)!r}):\n    print('held', flush=True); time.sleep(60)")],
        stdout=subprocess.PIPE, text=True)  # fmt: skip
    try:
        assert holder.stdout.readline().strip() == "held"
        with pytest.raises(InvalidConfig, match="being written by another suf process"), exclusive(out):
            pass
    finally:
        holder.kill()
        holder.wait()
    with exclusive(out):  # the kernel released the dead process's lock
        assert lock_path(out).exists()


def test_the_lock_is_reentrant_and_finished_folders_have_the_umasks_mode(tmp_path):
    import os

    out = tmp_path / "ckpt"
    with exclusive(out), staged_folder(out, "plan", _is_plan) as stage:  # a run ships under its own lock
        (stage / "plan.txt").write_text("1")
    mask = os.umask(0)
    os.umask(mask)
    assert out.stat().st_mode & 0o777 == 0o777 & ~mask


def test_no_output_is_written_inside_a_dataset_or_checkpoint(tmp_path):
    dataset = tmp_path / "ds"
    dataset.mkdir()
    (dataset / "manifest.json").write_text("{}")
    with pytest.raises(InvalidConfig, match="inside"), staged_folder(dataset / "sub", "plan", _is_plan):
        pass
    assert not (dataset / "sub").exists()


def test_a_killed_runs_staging_folder_is_removed_by_the_next_run(tmp_path):
    out = tmp_path / "run"
    dead = tmp_path / ".run.staging-abc123"  # what kill -9 during a staged write leaves
    dead.mkdir()
    (dead / "plan.txt").write_text("half")
    (tmp_path / ".other.staging-x").mkdir()  # another folder's: not ours to touch
    with staged_folder(out, "plan", _is_plan) as stage:
        (stage / "plan.txt").write_text("1")
    assert not dead.exists() and (tmp_path / ".other.staging-x").exists()
