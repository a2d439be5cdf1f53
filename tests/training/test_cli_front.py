"""The front door: help texts, ``--version``, messages a new user meets first."""

import argparse
import json
import re

import pytest

from training.cli.main import build_parser, main, package_version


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
    code, out, _ = run(capsys, "--version")
    assert code == 0 and out.strip() == f"suf {package_version()}"
    assert re.fullmatch(r"\d+\.\d+\.\d+\S*", package_version())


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
