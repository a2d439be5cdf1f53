import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

from training.cli.main import main


def run(capsys, *argv):
    code = main(list(argv))
    out = capsys.readouterr()
    return code, out.out, out.err


def rho_of(text):
    return float(re.search(r"\| rho \[N\] \| ([0-9.]+) \|", text).group(1))


def test_suf_nominal_anymal_prints_43_8(capsys, tmp_path):
    code, out, _ = run(capsys, "suf", "--robot", "anymal_kinova", "--json", str(tmp_path / "r.json"))
    assert code == 0
    assert rho_of(out) == pytest.approx(43.8, abs=0.05)
    assert "Binding constraints" in out and "friction" in out
    payload = json.loads((tmp_path / "r.json").read_text())
    assert payload["rho"] == pytest.approx(43.84, abs=0.01)


def test_suf_reads_a_state_file(capsys, tmp_path):
    run(capsys, "suf", "--json", str(tmp_path / "r.json"))
    state = json.loads((tmp_path / "r.json").read_text())["state"]
    (tmp_path / "s.json").write_text(json.dumps(state))
    code, out, _ = run(capsys, "suf", "--state", str(tmp_path / "s.json"), "--limb-lock")
    assert code == 0 and rho_of(out) == pytest.approx(43.8, abs=0.05)
    assert "Limb lock" in out and "LF_FOOT" in out


def test_suf_reports_invalid_state_with_nonzero_exit(capsys, tmp_path):
    run(capsys, "suf", "--json", str(tmp_path / "r.json"))
    state = json.loads((tmp_path / "r.json").read_text())["state"]
    state["tau"][0] = 500.0
    (tmp_path / "s.json").write_text(json.dumps(state))
    code, out, _ = run(capsys, "suf", "--state", str(tmp_path / "s.json"))
    assert code == 1 and "invalid_state" in out and "torque LF_HAA" in out


def test_robots_lists_both(capsys):
    code, out, _ = run(capsys, "robots")
    assert code == 0 and "anymal_kinova" in out and "panda" in out and "35.69" in out


def test_errors_exit_2_with_a_message(capsys):
    code, _, err = run(capsys, "suf", "--robot", "atlas")
    assert code == 2 and "registered robots: anymal_kinova, panda" in err
    code, _, err = run(capsys, "suf", "--frame", "nose")
    assert code == 2 and "valid choices" in err


def test_toml_robot_is_accepted(capsys):
    code, out, _ = run(capsys, "suf", "--robot", "docs/robot_spec_example.toml")
    assert code == 0 and "anymal_kinova_weak_arm" in out


def test_bench_writes_table(capsys, tmp_path):
    code, out, _ = run(capsys, "bench", "suf", "--states", "20", "--out", str(tmp_path / "b.md"))
    assert code == 0
    table = (tmp_path / "b.md").read_text()
    assert "batch throughput" in table and "solved: " in table
    assert json.loads((tmp_path / "b.json").read_text())["states"] == 20


def test_console_script_is_installed():
    suf = Path(sys.executable).parent / "suf"  # the script pip installed beside this interpreter
    assert suf.is_file(), f"no console script at {suf}: pip install -e . first"
    out = subprocess.run([str(suf), "robots"], capture_output=True, text=True, check=True)
    assert "panda" in out.stdout and "anymal_kinova" in out.stdout
    bad = subprocess.run([str(suf), "suf", "--robot", "atlas"], capture_output=True, text=True)
    assert bad.returncode == 2 and bad.stderr.startswith("error: unknown robot")


def test_an_out_of_range_option_is_one_error_line(capsys, tmp_path):
    code, _, err = run(capsys, "plan", "--task", "arm-line", "--knots", "2", "--out", str(tmp_path))
    assert code == 2 and "Traceback" not in err
    assert err.startswith("error: suf plan: argument --knots: must be >= 3")


def test_plan_refine_runs_the_coarse_to_fine_chain_and_refuses_bad_levels(tmp_path, capsys):
    import json

    from training.cli.main import main as cli

    out = tmp_path / "refined"
    argv = ["plan", "--task", "pick-place", "--objective", "torque", "--no-html", "--overwrite",
            "--out", str(out)]  # fmt: skip
    assert cli([*argv, "--refine", "5,9"]) == 0
    chain = json.loads((out / "summary.json").read_text())["chain"]
    assert [(c["objective"], c["knots"]) for c in chain] == [("feasible", 5), ("torque", 5), ("torque", 9)]
    assert "| torque | 9 |" in capsys.readouterr().out
    assert cli([*argv, "--refine", "5,9", "--refine-start", "restore"]) == 0
    chain = json.loads((out / "summary.json").read_text())["chain"]
    assert [(c["objective"], c["knots"]) for c in chain][2:] == [("feasible", 9), ("torque", 9)]
    assert cli([*argv, "--refine", "5,9", "--refine-start", "multipliers"]) == 2
    assert cli([*argv, "--refine", "9,5"]) == 2
    assert cli([*argv, "--refine", "5,9", "--knots", "11"]) == 2
