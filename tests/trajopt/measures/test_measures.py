"""The measure registry: every measure's batch is its per-state computation; names are checked."""

import ast
from pathlib import Path

import numpy as np
import pytest
from accuracy import TWO_SUF_RTOL

from datagen.labels import LABEL_MEASURES, affine_columns, best_columns, cone_columns, true_columns
from datagen.schema import COLUMNS
from surrogate.errors import InvalidConfig
from surrogate.features import TARGET_FEATURE_VERSIONS
from trajopt.measures import get_measure, get_target, measure_names, target_names
from trajopt.metrics.cone_volume import ForceCone
from trajopt.model.robots import load_robot
from trajopt.model.stances import StanceSamplerConfig, sample_stances

ROBOTS = {False: ("panda", "bench/specs/panda-2kg.toml"), True: ("panda", "anymal_kinova")}
"""The two robots each measure is checked on: fixed-base-only measures on the arm with and without payload."""


@pytest.fixture(scope="module")
def states_of():
    cache = {}

    def states(name):
        if name not in cache:
            robot = load_robot(name)
            sampler = StanceSamplerConfig(lifted_fraction=0.3)
            drawn, _ = sample_stances(robot, 3, np.random.default_rng(5), sampler)
            cache[name] = (robot, [d.state for d in drawn])
        return cache[name]

    return states


def _cases():
    for name in measure_names():
        floating = not get_measure(name).fixed_base_only
        for robot in ROBOTS[floating]:
            yield name, robot


@pytest.mark.parametrize("name, robot_name", list(_cases()))
def test_every_measure_of_a_batch_is_its_per_state_value(name, robot_name, states_of):
    measure = get_measure(name)
    robot, states = states_of(robot_name)
    options = {"cone": ForceCone()} if measure.needs_cone else {}
    batch = measure.values(measure.compute_many(robot, states, **options))
    one = np.array([measure.value(measure.compute(robot, s, **options)) for s in states])
    assert batch.shape == (len(states),) and np.isfinite(one).all(), (name, robot_name, one)
    np.testing.assert_allclose(batch, one, rtol=TWO_SUF_RTOL)


def test_an_unknown_name_is_refused_with_the_known_ones():
    with pytest.raises(InvalidConfig) as err:
        get_measure("rho")
    assert all(n in str(err.value) for n in measure_names())
    with pytest.raises(InvalidConfig, match="target must be one of affine, true"):
        get_target("vertex")  # a measure, but no surrogate learns it


def test_the_registry_holds_the_issue_measures_and_the_targets_of_the_checkpoints():
    assert {"affine", "true", "vertex", "best", "cone", "torque-expenditure", "manipulability",
            "force-polytope"} <= set(measure_names())  # fmt: skip
    assert set(target_names()) == set(TARGET_FEATURE_VERSIONS) == {"affine", "true", "cone", "best"}
    for name in target_names():
        m = get_target(name)
        assert m.feature_version == TARGET_FEATURE_VERSIONS[name] and m.unit == "N"
        assert m.value_column in m.columns and m.status_column in m.columns and m.kept
        assert name in LABEL_MEASURES[m.datagen_label]


def test_each_measure_names_the_columns_its_datagen_label_writes():
    written = {"affine": affine_columns(None), "true": true_columns(None), "cone": cone_columns(None),
               "best": best_columns(None)}  # fmt: skip
    assert {n for names in LABEL_MEASURES.values() for n in names} == set(written)
    for name, row in written.items():
        assert tuple(row) == get_measure(name).columns
        assert set(row) <= set(COLUMNS)


def test_options_are_checked():
    panda, anymal = load_robot("panda"), load_robot("anymal_kinova")
    cone = get_measure("cone")
    with pytest.raises(InvalidConfig, match="needs a force cone"):
        cone.compute_many(panda, [])
    with pytest.raises(InvalidConfig, match="fixed-base robots"):
        cone.compute_many(anymal, [], cone=ForceCone())
    with pytest.raises(InvalidConfig, match="takes options"):
        get_measure("affine").compute_many(panda, [], tol=0.1)


ROOT = Path(__file__).resolve().parents[3]


def _target_branches(path: Path):
    """``x.target == "cone"``-like comparisons of a target (or label) with a measure's name in ``path``."""
    names = set(measure_names()) | set(LABEL_MEASURES)
    for node in ast.walk(ast.parse(path.read_text())):
        if not isinstance(node, ast.Compare):
            continue
        sides = [node.left, *node.comparators]
        named = any(isinstance(s, (ast.Name, ast.Attribute)) and (getattr(s, "id", None) or s.attr)
                    in ("target", "label") for s in sides)  # fmt: skip
        flat = [e for s in sides for e in (s.elts if isinstance(s, ast.Tuple) else [s])]
        literal = [e.value for e in flat if isinstance(e, ast.Constant)]
        if named and any(v in names for v in literal):
            yield f"{path.relative_to(ROOT)}:{node.lineno}"


def test_no_code_branches_on_a_target_name():
    paths = [p for package in ("surrogate", "trajopt", "datagen", "training", "bench")
             for p in sorted((ROOT / package).rglob("*.py"))]  # fmt: skip
    found = [hit for path in paths for hit in _target_branches(path)]
    assert not found, f"look the measure up (trajopt.measures.get_measure) instead: {found}"


def test_the_judge_reads_no_objective_and_the_model_no_suf_program():
    for path, forbidden in (("trajopt/transcription/judge.py", "trajopt.transcription.objectives"),
                            ("trajopt/model", "trajopt.suf")):  # fmt: skip
        files = [ROOT / path] if path.endswith(".py") else sorted((ROOT / path).rglob("*.py"))
        for f in files:
            imported = [n.module for n in ast.walk(ast.parse(f.read_text())) if isinstance(n, ast.ImportFrom)]
            assert not [m for m in imported if m and m.startswith(forbidden)], f
