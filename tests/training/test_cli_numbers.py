"""Every number option of every ``suf`` command refuses inf, nan and out-of-range values (issue 28).

The parser is walked, not listed by hand, so that an option added later is checked too
(options with a fixed set of ``choices`` are checked by argparse itself).
"""

import argparse

import pytest

from training.cli.main import build_parser


def _commands(parser, prefix=()):
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield from _commands(sub, (*prefix, name))
    yield prefix, parser


def _number_options():
    for prefix, parser in _commands(build_parser()):
        for action in parser._actions:
            kind = getattr(action.type, "__name__", "")
            if action.option_strings and action.choices is None and kind.split(" ")[0] in ("float", "int"):
                yield prefix, action


NUMBER_OPTIONS = list(_number_options())


def test_every_number_option_has_a_checked_type():
    plain = [(" ".join(p), a.option_strings[0]) for p, a in _number_options() if a.type in (float, int)]
    assert not plain, plain  # a bare float or int type would take inf, nan or 10**30
    assert len(NUMBER_OPTIONS) > 50


IDS = [" ".join(p) + " " + a.option_strings[-1] for p, a in NUMBER_OPTIONS]


@pytest.mark.parametrize(("prefix", "action"), NUMBER_OPTIONS, ids=IDS)
def test_a_number_option_refuses_inf_and_nan(prefix, action):
    for text in ("inf", "-inf", "nan", "1e400"):
        with pytest.raises(argparse.ArgumentTypeError):
            action.type(text)


@pytest.mark.parametrize("argv", [
    ["plan", "--ipopt-print-level", "13"], ["plan", "--ipopt-print-level", "4294967296"],
    ["datagen", "--out", "x", "--seed", str(10**23)], ["datagen", "--out", "x", "--cone-faces", "100000000"],
    ["datagen", "--out", "x", "--cone-axis", "inf", "0", "0"], ["plan", "--duration", "inf"],
    ["plan", "--kappa", "inf"], ["plan", "--trust-weight", "inf"], ["train", "--data", "d", "--out", "o",
    "--lr", "inf"], ["learn", "--robot", "panda", "--out", "o", "--kappa", "nan"],
])  # fmt: skip
def test_the_campaigns_numbers_are_refused_by_the_parser(argv, capsys):
    with pytest.raises(SystemExit) as exc:
        build_parser().parse_args(argv)
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith("error:") and err.count("\n") == 1, err
