"""Every benchmark, declared once: its name, help, options, run function and default output.

``suf bench NAME`` is built from this table (:mod:`training.cli.bench`). A benchmark is the
module ``bench/<module>.py`` beside the tables it writes; its ``run(args)`` reads the options
declared here, writes ``--out`` (and the sibling ``outputs``) and returns the text to print.
To add one: write the module with its ``run``, then a :class:`Benchmark` row below.

The table imports no benchmark module (they import torch or CasADi): a module is imported
when its benchmark runs, so ``suf --help`` stays light.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from types import MappingProxyType

from trajopt.defaults import DEFAULTS
from trajopt.model.robots import DEFAULT_ROBOT, load_robot
from trajopt.transcription.problem import SURROGATE_FORMS

ROBOT = "{robot}"
"""Stands, in an option's help, for the command line's description of a robot (its registered names)."""


@dataclass(frozen=True)
class Option:
    """One command-line option: its flags and the keywords of ``argparse``'s ``add_argument``.

    A ``type`` keyword is the name of an argparse type in :mod:`training.cli.common`
    (``"positive_int"``), so that this table imports nothing from the command line above it.
    """

    flags: tuple[str, ...]
    kwargs: Mapping = field(default_factory=dict)


def option(*flags: str, **kwargs) -> Option:
    """An :class:`Option` with ``flags`` and ``add_argument``'s ``kwargs``."""
    return Option(flags, MappingProxyType(kwargs))


@dataclass(frozen=True)
class Benchmark:
    """One ``suf bench`` command."""

    name: str
    help: str
    module: str
    """``bench.<name>``: the module whose ``run(args) -> str`` runs it."""
    out: str | None
    """Default ``--out``; ``{robot}`` in it stands for the name of ``--robot``'s robot."""
    out_help: str = ""
    options: tuple[Option, ...] = ()
    outputs: tuple[str, ...] = (".json",)
    """Suffixes of the files written beside ``--out`` (each refused if it exists, unless --overwrite)."""
    quiet: bool = False
    """It has a progress bar, and ``--quiet`` to hide it."""

    @property
    def named_after_robot(self) -> bool:
        """Whether the default ``--out`` depends on ``--robot``."""
        return self.out is not None and "{robot}" in self.out

    def default_out(self, args) -> str:
        """``--out`` when it was not given: :attr:`out`, named after the robot of ``args.robot``."""
        return self.out.format(robot=load_robot(args.robot).name)

    def runner(self) -> Callable:
        """The benchmark's ``run(args) -> str`` (its module imported now)."""
        return importlib.import_module(self.module).run


ROBOT_OPTION = option("--robot", default=DEFAULT_ROBOT, help=ROBOT)
SEED = option("--seed", type="seed_int", default=0, help="stance sampler seed")
TABLE = "Markdown table (its JSON beside it)"
TASKS = option("--tasks", nargs="+", default=["pick-place", "hand-wheel"], help="registered tasks")
LIFTED = "random stances (a quarter with a lifted foot)"

BENCHMARKS = (
    Benchmark("suf", "SUF solve time and batch throughput", "bench.suf_solver", "bench/suf.md", TABLE, (
        ROBOT_OPTION,
        option("--states", type="positive_int", default=1000, help="random stances to time"),
        SEED,
        option("--repeats", type="positive_int", default=3,
               help="timed passes over the states; the best is kept"),
    )),
    Benchmark("true-suf", "LPs and time of the certified true SUF ρ* (docs/DESIGN.md §3.2)", "bench.rho_star",
              "bench/true_suf-{robot}.md", options=(
        ROBOT_OPTION,
        option("--states", type="positive_int", default=500, help=LIFTED),
        SEED,
        option("--tol", type="positive_float", default=DEFAULTS.rho_star_tol,
               help="certified gap upper − lower [N]"),
    )),
    Benchmark("vertex", "the vertex rule vs the affine SUF and ρ* (docs/DESIGN.md §3.4)", "bench.vertex",
              "bench/vertex-{robot}.md", quiet=True, options=(
        ROBOT_OPTION,
        option("--states", type="positive_int", default=200, help=LIFTED),
        SEED,
        option("--directions", type=int, nargs="+", choices=(12, 42, 162, 642), default=[12, 42, 162],
               help="polytopes (vertex counts)"),
    )),
    Benchmark("chapter3", "the thesis' g_A–g_F objectives on panda (docs/DESIGN.md §4.1)", "bench.chapter3",
              "bench/chapter3.md", "Markdown report (JSON and PNG beside it)", outputs=(".json", ".png"),
              quiet=True, options=(
        option("--payload-spec", default="bench/specs/panda-2kg.toml", help="the robot with its payload"),
        option("--pairs", type="nonnegative_int", default=5,
               help="random target pairs besides the fixed one"),
        option("--cone-checkpoint", nargs=2, default=["checkpoints/panda-cone", "checkpoints/panda-2kg-cone"],
               metavar=("PLAIN", "PAYLOAD"),
               help="g_F surrogates without and with the payload ('none': no g_F row)"),
    )),
    Benchmark("trajopt", "growth of trajectory optimisation with the horizon", "bench.transcription",
              "bench/trajopt.md", TABLE, outputs=(".json", ".png"), options=(
        ROBOT_OPTION,
        option("--knots", type="knot_count", nargs="+", default=[11, 21, 41, 81], help="knot counts to run"),
        TASKS,
        option("--objectives", nargs="+", default=["torque", "suf-exact", "suf-surrogate"],
               help="objectives (each with its warm-start chain)"),
        option("--checkpoint", help="surrogate of suf-surrogate (default: checkpoints/ROBOT)"),
        option("--no-refine", action="store_true", help="skip the coarse-to-fine chains"),
    )),
    Benchmark("levers", "each lever against the SUF objectives' iteration growth", "bench.levers",
              "bench/levers.md", TABLE, options=(
        ROBOT_OPTION,
        option("--knots", type="knot_count", nargs="+", default=[11, 41, 81], help="knot counts to run"),
        TASKS,
        option("--checkpoint", help="surrogate of the suf-surrogate levers (default: checkpoints/ROBOT; "
               "'none': suf-exact only)"),
        option("--max-iter", type="positive_int", default=500, help="IPOPT iterations per lever solve"),
        option("--without", nargs="+", default=[], metavar="TEXT",
               help="leave out the levers whose name contains TEXT ('variable scaling')"),
    )),
    Benchmark("gap", "gap (ρ* − ρ_affine)/ρ* of datasets labelled --label both", "bench.gap", "bench/gap.md",
              "Markdown report (JSON and PNG beside it)", outputs=(".json", ".png"), options=(
        option("--data", nargs="+", required=True, help="dataset folders (stances and plans, any robots)"),
    )),
    Benchmark("compare", "surrogate planner vs exact bilevel formulation (held-out tasks)", "bench.compare",
              "bench/compare.md", "Markdown report (its JSON beside it)", quiet=True, options=(
        option("--robot", action="append", help=ROBOT + " (repeatable; default: anymal_kinova and panda)"),
        option("--task", action="append", help="override the tasks (default: the §5 set per robot)"),
        option("--checkpoint", action="append", help="ROBOT=PATH, ROBOT its --robot text or name; PATH alone "
               "for one robot (default: checkpoints/ROBOT)"),
        option("--true-checkpoint", action="append",
               help="ROBOT=PATH of the ρ* surrogate (default: checkpoints/ROBOT-true)"),
        option("--no-true", action="store_true", help="skip the suf-surrogate-true objective"),
        option("--target", choices=("affine", "true"), default="affine",
               help="affine: every surrogate, judged mainly by the affine SUF; true: the ρ* comparison "
               "(torque, suf-exact, suf-vertex, suf-surrogate-true), DESIGN §3.4"),
        option("--directions", type=int, nargs="+", choices=(12, 42, 162, 642),
               help="suf-vertex polytopes to add (default with --target true: 12 42)"),
        option("--instances", type="positive_int", default=DEFAULTS.compare_instances,
               help="held-out instances per task"),
        option("--knots", type="knot_count", default=DEFAULTS.compare_knots,
               help="knots of every held-out instance"),
    )),
    Benchmark("rounds", "exploitation gap of suf-surrogate plan datasets, one per round", "bench.rounds",
              "bench/rounds.md", "Markdown table", outputs=(), options=(
        option("--data", nargs="+", required=True, help="datasets of suf-surrogate plans, in round order"),
        option("--target", choices=("affine", "true"), default="affine",
               help="the label the planning checkpoints learned (the error is against it)"),
    )),
    Benchmark("speed", "per-knot functions: set-up, evaluation, whole chains (docs/DESIGN.md §4.3)",
              "bench.speed", "bench/speed.md", TABLE, quiet=True, options=(
        option("--robot", default="anymal_kinova", help=ROBOT),
        option("--task", default="pick-place", help="registered task"),
        option("--objectives", nargs="+", default=["torque", "suf-exact", "suf-vertex", "suf-surrogate"],
               help="objectives to plan"),
        option("--knots", type="knot_count", nargs="+", default=[11, 21, 41], help="knot counts to run"),
    )),
    Benchmark("surrogate-speed", "the learned planner's forms against torque and suf-exact",
              "bench.surrogate_speed", "bench/surrogate_speed.md", TABLE, quiet=True, options=(
        option("--knots", type="knot_count", nargs="+", default=[11, 21, 41], help="knot counts to run"),
        option("--forms", nargs="+", default=list(SURROGATE_FORMS), choices=SURROGATE_FORMS,
               help="surrogate forms to compare"),
    )),
    Benchmark("ablation", "fidelity techniques of the learned planner, one row each", "bench.ablation",
              "bench/ablation.md", "Markdown report (its JSON beside it)", quiet=True, options=(
        option("--robot", required=True, help=ROBOT),
        option("--task", action="append", help="tasks (default: the robot's registered tasks)"),
        option("--variant", action="append", required=True,
               help="LABEL=CHECKPOINT[,members=N][,kappa=K][,trust=B] (repeatable)"),
        option("--instances", type="positive_int", default=5, help="held-out instances per task"),
        option("--knots", type="knot_count", default=DEFAULTS.compare_knots, help="knots per instance"),
    )),
    Benchmark("results", "assemble docs/RESULTS.md from the tables the benchmarks wrote", "bench.results",
              "docs/RESULTS.md", "the results page to write", outputs=(), options=(
        option("--root", default=".", help="project folder holding bench/ and checkpoints/"),
    )),
)  # fmt: skip
"""The ``suf bench`` commands, in the order ``suf bench --help`` lists them."""
