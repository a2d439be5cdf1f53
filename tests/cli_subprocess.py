"""The installed ``suf`` run as a user runs it, one subprocess a call, and what a refusal must look like."""

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SUF = str(Path(sys.executable).parent / "suf")


def suf(*argv, cwd=ROOT, timeout=300):
    return subprocess.run([SUF, *map(str, argv)], capture_output=True, text=True, cwd=cwd, timeout=timeout)


def refused(result, code=2, match=""):
    """One ``error:`` line, first, holding ``match``; exit ``code``; no traceback."""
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
