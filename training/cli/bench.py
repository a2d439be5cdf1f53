"""``suf bench ...``: the table of :mod:`bench.registry` as argparse subcommands, and their dispatch.

Each benchmark declares its options, run function and outputs there, beside its code in :mod:`bench`;
this module only turns a row into a parser and prints what the run returns and the files it wrote.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable, Iterable
from pathlib import Path

from bench.files import outputs_of
from bench.registry import BENCHMARKS, ROBOT, Benchmark, Option
from training.cli import common
from training.cli.outputs import add_out_file, guarded


def argparse_keywords(opt: Option) -> dict:
    """``add_argument``'s keywords of ``opt``: its ``type`` name resolved, the robot help filled in."""
    kwargs = dict(opt.kwargs)
    if isinstance(kwargs.get("type"), str):
        kwargs["type"] = getattr(common, kwargs["type"])
    if "help" in kwargs:
        kwargs["help"] = kwargs["help"].replace(ROBOT, common.ROBOT_HELP)
    return kwargs


def written(paths: Iterable[Path]) -> str:
    """``written: A, B and C``."""
    names = [str(p) for p in paths]
    return "written: " + (f"{', '.join(names[:-1])} and {names[-1]}" if len(names) > 1 else names[0])


def command(benchmark: Benchmark) -> Callable[[argparse.Namespace], int]:
    """The function ``suf bench NAME`` calls: run the benchmark, print its text and the files written."""

    def run(args: argparse.Namespace) -> int:
        text = benchmark.runner()(args)
        if text:
            print(text)
        print(written(outputs_of(args.out, benchmark.outputs)))
        return 0

    run.__name__ = run.__qualname__ = f"bench_{benchmark.name.replace('-', '_')}"
    run.__doc__ = f"``suf bench {benchmark.name}``: {benchmark.help}."
    return run


def add_benchmark(bench_sub, benchmark: Benchmark) -> argparse.ArgumentParser:
    """Add ``suf bench NAME``: the benchmark's options, then ``--out``, ``--overwrite`` (and ``--quiet``)."""
    p = bench_sub.add_parser(benchmark.name, help=benchmark.help)
    for opt in benchmark.options:
        p.add_argument(*opt.flags, **argparse_keywords(opt))
    if benchmark.named_after_robot:
        default = benchmark.out.format(robot="ROBOT")
        add_out_file(p, None, benchmark.out_help or f"default: {default}")
    else:
        add_out_file(p, benchmark.out, help=benchmark.out_help)
    if benchmark.quiet:
        p.add_argument("--quiet", action="store_true", help="no progress bar")
    default_out = benchmark.default_out if benchmark.named_after_robot else None
    p.set_defaults(func=guarded(command(benchmark), benchmark.outputs, default_out), outputs={"out": "file"})
    return p


def register(sub, bench_sub) -> None:
    """Add ``suf bench NAME`` for every benchmark of :data:`bench.registry.BENCHMARKS`."""
    for benchmark in BENCHMARKS:
        add_benchmark(bench_sub, benchmark)
    common.add_figure_format(bench_sub, [b.name for b in BENCHMARKS if ".png" in b.outputs])
