"""The installed ``suf`` runs every thread pool with one thread unless ``--threads N`` (issue 28 §2).

Each case is a fresh process whose environment names no thread count, as a user's shell.
"""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from training.cli.threads import THREAD_VARIABLES

SUF = str(Path(sys.executable).parent / "suf")


def pools(tmp_path, *argv):
    env = {k: v for k, v in os.environ.items() if k not in THREAD_VARIABLES}
    out = tmp_path / "info.json"
    argv = [SUF, "info", "--torch", "--json", out, *argv]
    r = subprocess.run(argv, capture_output=True, text=True, env=env, timeout=300)
    assert r.returncode == 0, r.stderr
    return json.loads(out.read_text())["pools"]


def test_every_pool_has_one_thread_by_default(tmp_path):
    found = pools(tmp_path)
    apis = {p["api"] for p in found}
    assert "openblas" in apis and "intra-op" in apis, found  # numpy's BLAS and torch are both loaded
    assert all(p["threads"] == 1 for p in found), found


@pytest.mark.skipif((os.cpu_count() or 1) < 2, reason="a second thread needs a second core")
def test_threads_option_sizes_every_pool(tmp_path):
    found = pools(tmp_path, "--threads", "2")
    assert all(p["threads"] == 2 for p in found), found


def test_threads_option_is_bounded(tmp_path):
    r = subprocess.run([SUF, "info", "--threads", "0"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 2 and r.stderr.startswith("error:") and "Traceback" not in r.stderr


def test_the_commands_that_train_take_threads():
    from training.cli.main import build_parser

    parser = build_parser()
    for argv in (["train", "--data", "d", "--out", "o"], ["learn", "--robot", "panda", "--out", "o"],
                 ["rl", "train", "--out", "o"]):  # fmt: skip
        assert parser.parse_args([*argv, "--threads", "2"]).threads == 2


def test_info_json_on_standard_output_is_json_alone():
    r = subprocess.run([SUF, "info", "--json", "-"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0 and json.loads(r.stdout)["threads"] == 1


def test_no_progress_monitor_thread_runs_after_a_bar(tmp_path):
    code = ("import threading, tqdm\nfrom training.cli.threads import stop_progress_monitor\n"
            "stop_progress_monitor()\nlist(tqdm.tqdm(range(3), disable=False))\n"
            "print(sorted(t.name for t in threading.enumerate()))")  # fmt: skip
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0 and "tqdm_monitor" not in r.stdout and "MainThread" in r.stdout, r
