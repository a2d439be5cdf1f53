"""The front door: help texts, ``--version``, messages a new user meets first."""

import argparse
import contextlib
import io
import json
import re
import tomllib
from pathlib import Path

import pytest

from training.cli.main import build_parser, main
from trajopt import __version__


def run(capsys, *argv):
    code = main(list(argv))
    out = capsys.readouterr()
    return code, out.out, out.err


def parsers(parser=None, name="suf"):
    """Every parser of ``suf`` and its subcommands, with its command line."""
    parser = parser or build_parser()
    yield name, parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sub_name, sub in action.choices.items():
                yield from parsers(sub, f"{name} {sub_name}")


def option_helps(help_text: str) -> list[str]:
    """The help of each option of a ``--help`` text, one string per option (continuation lines joined)."""
    body = help_text.split("\n\n", 1)[-1]
    entries, current = [], []
    for line in body.splitlines():
        if re.match(r"^  \S", line) and current:  # a new option or positional
            entries.append(" ".join(" ".join(current).split()))
            current = []
        current.append(line)
    entries.append(" ".join(" ".join(current).split()))
    return entries


def test_every_help_states_a_default_at_most_once():
    walked = 0
    for name, parser in parsers():
        for entry in option_helps(parser.format_help()):
            assert entry.count("(default: ") <= 1, f"{name}: {entry}"
            assert "(default: None)" not in entry, f"{name}: {entry}"
            assert "(required) (default" not in entry, f"{name}: {entry}"
        walked += 1
    assert walked > 20  # every group and every bench and rl subcommand


def test_help_still_shows_informative_defaults_and_required(capsys):
    code, out, _ = run(capsys, "train", "--help")
    text = " ".join(out.split())
    assert code == 0 and "(default: 400)" in text and "(required)" in text


def test_version_prints_the_package_version(capsys):
    project = tomllib.loads((Path(__file__).resolve().parents[2] / "pyproject.toml").read_text())["project"]
    assert __version__ == project["version"]  # one version: the package's and the distribution's
    code, out, _ = run(capsys, "--version")
    assert code == 0 and out.strip() == f"suf {project['version']}"


def test_top_level_help_names_the_rl_environment(capsys):
    code, out, _ = run(capsys, "--help")
    assert code == 0 and "suf/RobustStance-v1" in out and "RobustStance-v0" not in out


def test_datagen_samples_help_and_message_agree(capsys, tmp_path):
    code, out, _ = run(capsys, "datagen", "--help")
    text = " ".join(out.split())
    assert "(required with --source stances or plans" in text
    code, _, err = run(capsys, "datagen", "--robot", "panda", "--out", str(tmp_path / "d0"))
    assert code == 2 and "--samples N (N >= 1) is required with --source stances" in err
    code, _, err = run(capsys, "datagen", "--robot", "panda", "--samples", "0", "--out", str(tmp_path / "d0"))
    assert code == 2 and "must be >= 1" in err
    assert not (tmp_path / "d0").exists()


@pytest.mark.parametrize("robot", ["panda", "anymal_kinova"])
def test_suf_json_is_a_state_file(capsys, tmp_path, robot):
    """``suf suf --json s.json`` then ``suf suf --state s.json``: same state, same SUF, same robot."""
    code, _, _ = run(capsys, "suf", "--robot", robot, "--json", str(tmp_path / "s.json"))
    assert code == 0
    first = json.loads((tmp_path / "s.json").read_text())
    code, out, _ = run(capsys, "suf", "--state", str(tmp_path / "s.json"), "--json", str(tmp_path / "t.json"))
    assert code == 0 and f"of {robot}, s.json (given state)" in out
    second = json.loads((tmp_path / "t.json").read_text())
    assert second["robot"] == robot and second["state"] == first["state"]
    assert second["rho"] == pytest.approx(first["rho"], abs=1e-6)


def test_suf_state_of_an_unregistered_robot_asks_for_its_spec(capsys, tmp_path):
    run(capsys, "suf", "--robot", "panda", "--json", str(tmp_path / "s.json"))
    payload = json.loads((tmp_path / "s.json").read_text())
    (tmp_path / "s.json").write_text(json.dumps({**payload, "robot": "my_arm"}))
    code, _, err = run(capsys, "suf", "--state", str(tmp_path / "s.json"))
    assert code == 2 and "'my_arm'" in err and "--robot" in err


@pytest.fixture(scope="module")
def plan_5(tmp_path_factory):
    """A 5-knot torque plan of panda's arm-line, with what ``suf plan`` printed."""
    out = tmp_path_factory.mktemp("front") / "plan"
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        code = main(["plan", "--robot", "panda", "--task", "arm-line", "--objective", "torque",
                     "--knots", "5", "--no-html", "--out", str(out)])  # fmt: skip
    assert code == 0
    return out, printed.getvalue()


def test_plan_prints_the_tolerance_of_its_limit_violations(plan_5):
    _, printed = plan_5
    assert "| largest limit overshoot (q, v, τ); a violation only above max(2e-08, 1e-08·abs(limit)) |" \
        in printed


def test_summary_json_has_a_format_and_each_statistic_once(plan_5):
    out, _ = plan_5
    summary = json.loads((out / "summary.json").read_text())
    assert summary["format"] == "suf-plan-summary/2"
    assert not [k for k in summary if k.startswith("suf_")]  # no flat copies of the nested statistics
    for key in ("suf", "true_suf"):
        stats = summary[key]
        assert {"min", "mean", "max", "failed_knots"} <= set(stats)
        assert stats["min"] <= stats["mean"] <= stats["max"] and stats["failed_knots"] == 0
    assert summary["knots"] == 5
    assert summary["chain"][-1]["exact_suf_mean"] == pytest.approx(summary["suf"]["mean"])


def test_analyze_says_knots_and_intervals(plan_5, tmp_path, capsys):
    out, _ = plan_5
    code, printed, _ = run(capsys, "analyze", str(out), "--out", str(tmp_path / "an"))
    assert code == 0
    assert "| knots | 5 |" in printed
    assert "| intervals judged (knots 0 … M−2, each with its τ, λ) | 4 |" in printed


def test_analyze_of_a_missing_file_says_it_does_not_exist(capsys, tmp_path):
    code, _, err = run(capsys, "analyze", str(tmp_path / "d1"), "--out", str(tmp_path / "x"))
    assert code == 2 and f"{tmp_path / 'd1'} does not exist" in err and "npz" not in err
    assert not (tmp_path / "x").exists()


def test_train_writes_a_tensorboard_log_of_its_losses(capsys, tmp_path):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    data, out = tmp_path / "d", tmp_path / "ck"
    assert run(capsys, "datagen", "--robot", "panda", "--samples", "60", "--workers", "1", "--quiet",
               "--out", str(data))[0] == 0  # fmt: skip
    code, printed, _ = run(capsys, "train", "--data", str(data), "--hidden", "8", "--epochs", "4",
                           "--patience", "4", "--members", "2", "--quiet", "--out", str(out))  # fmt: skip
    assert code == 0 and "tensorboard/" in printed
    for member in ("member_0", "member_1"):
        events = list((out / "tensorboard" / member).glob("events.out.tfevents.*"))
        assert len(events) == 1
        log = EventAccumulator(str(events[0]))
        log.Reload()
        assert {"loss/train", "loss/val"} <= set(log.Tags()["scalars"])
        steps = [e.step for e in log.Scalars("loss/train")]
        assert steps == [0, 1, 2, 3] and all(e.value > 0 for e in log.Scalars("loss/val"))
