"""The benchmark table (bench/registry.py) as `suf bench` commands, and the one report writer."""

import argparse
import importlib
import json
import sys
import types

import pytest

from bench.registry import BENCHMARKS, Benchmark, option
from bench.report import write_report
from training.cli import common
from training.cli.bench import add_benchmark, written
from training.cli.main import build_parser, main


def _bench_parser(name: str) -> argparse.ArgumentParser:
    sub = next(a for a in build_parser()._actions if a.dest == "command").choices["bench"]
    return next(a for a in sub._actions if a.dest == "bench").choices[name]


def test_every_benchmark_is_a_command_with_a_run_function_and_known_option_types():
    names = [b.name for b in BENCHMARKS]
    assert len(set(names)) == len(names)
    for b in BENCHMARKS:
        assert callable(importlib.import_module(b.module).run), b.module
        for opt in b.options:
            kind = opt.kwargs.get("type")
            assert not isinstance(kind, str) or callable(getattr(common, kind, None)), (b.name, kind)
        assert _bench_parser(b.name).get_default("outputs") == {"out": "file"}


def test_defaults_come_from_the_table():
    args = build_parser().parse_args(["bench", "suf"])
    assert (args.states, args.repeats, args.out, args.overwrite) == (1000, 3, "bench/suf.md", False)
    args = build_parser().parse_args(["bench", "compare", "--robot", "panda", "--robot", "anymal_kinova"])
    assert args.robot == ["panda", "anymal_kinova"] and args.target == "affine" and args.quiet is False
    with pytest.raises(SystemExit):
        build_parser().parse_args(["bench", "suf", "--states", "0"])  # positive_int, resolved by name


def test_a_default_out_named_after_the_robot():
    vertex = next(b for b in BENCHMARKS if b.name == "vertex")
    assert vertex.named_after_robot and vertex.default_out(argparse.Namespace(robot="panda")) == (
        "bench/vertex-panda.md"
    )
    assert "default: bench/vertex-ROBOT.md" in _bench_parser("vertex").format_help()
    assert build_parser().parse_args(["bench", "vertex"]).out is None  # filled in when it runs


def test_the_guard_refuses_every_declared_output_before_the_run(tmp_path, capsys):
    (tmp_path / "t.png").write_text("keep")
    assert main(["bench", "gap", "--data", str(tmp_path / "none"), "--out", str(tmp_path / "t.md")]) == 2
    assert "t.png" in capsys.readouterr().err and (tmp_path / "t.png").read_text() == "keep"


def test_a_new_row_becomes_a_command_that_prints_its_text_and_files(tmp_path, capsys, monkeypatch):
    module = types.ModuleType("bench_fake")
    module.run = lambda args: write_report(args.out, "Fake", f"n = {args.n}\n", {"n": args.n})
    monkeypatch.setitem(sys.modules, "bench_fake", module)
    row = Benchmark("fake", "a test row", "bench_fake", str(tmp_path / "f.md"), "the table",
                    (option("--n", type="positive_int", default=2, help="a count"),))  # fmt: skip
    parser = argparse.ArgumentParser()
    add_benchmark(parser.add_subparsers(), row)
    args = parser.parse_args(["fake", "--n", "5"])
    assert args.func(args) == 0
    out = capsys.readouterr().out
    assert out == f"# Fake\n\nn = 5\n\nwritten: {tmp_path / 'f.md'} and {tmp_path / 'f.json'}\n"
    assert json.loads((tmp_path / "f.json").read_text()) == {"n": 5}


def test_write_report_writes_the_markdown_json_and_figures(tmp_path):
    drawn = []
    figures = {".png": lambda path: drawn.append(path) or path.write_text("png")}
    text = write_report(tmp_path / "sub" / "r.md", "Title", "body\n", {"x": [1.5]}, figures=figures)
    assert text == "# Title\n\nbody\n" == (tmp_path / "sub" / "r.md").read_text()
    assert (tmp_path / "sub" / "r.json").read_text() == '{\n  "x": [\n    1.5\n  ]\n}\n'
    assert drawn == [tmp_path / "sub" / "r.png"]
    stamped = write_report(tmp_path / "s.md", None, "# Own heading\n", stamp=True)
    assert stamped.startswith("# Own heading\n\nRun on ") and not (tmp_path / "s.json").exists()


def test_written_names_every_file():
    assert written(["a.md"]) == "written: a.md"
    assert written(["a.md", "a.json", "a.png"]) == "written: a.md, a.json and a.png"
