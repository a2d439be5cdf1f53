"""Hostile use of ``suf plan``, ``suf analyze``, robot specs, state and trajectory files and ``suf rl``
through the installed ``suf`` (issue 28 §3): one ``error:`` line, the documented exit code, and no
lost or half-written output folder. Each case is a subprocess, as a user runs it."""

import hashlib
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

import pytest

pytestmark = pytest.mark.slow  # one subprocess per case: `make test` runs them, `make test-fast` does not
ROOT = Path(__file__).resolve().parents[2]
SUF = str(Path(sys.executable).parent / "suf")
QUICK_PLAN = ("plan", "--task", "arm-line", "--knots", "4")


def suf(*argv, cwd=ROOT, timeout=300):
    return subprocess.run([SUF, *map(str, argv)], capture_output=True, text=True, cwd=cwd, timeout=timeout)


def refused(result, code=2, match=""):
    err = result.stderr
    assert result.returncode == code, (result.returncode, err[-2000:], result.stdout[-1000:])
    assert "Traceback" not in err, err[-2000:]
    errors = [line for line in err.splitlines() if "error:" in line]
    assert len(errors) == 1 and err.startswith("error:"), err[-2000:]
    assert match in errors[0], (match, errors[0])
    return errors[0]


def ok(result):
    assert result.returncode == 0, (result.returncode, result.stderr[-2000:], result.stdout[-1000:])
    return result


def digest(folder: Path) -> dict[str, str]:
    """Every file of a folder and its SHA-256."""
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(folder.iterdir())}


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


def interrupt_in_ipopt(argv, solves_before=2, iterations=2, timeout=300):
    """Run ``suf`` on a terminal (IPOPT prints line by line) and Ctrl-C it inside an IPOPT solve.

    The signal goes once ``solves_before`` solves have ended and the next has printed
    ``iterations`` iteration lines: IPOPT is running, whatever the machine's speed.
    """
    master, slave = pty.openpty()
    p = subprocess.Popen([SUF, *map(str, argv)], stdout=slave, stderr=subprocess.PIPE, cwd=ROOT)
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
