"""`suf plan`'s check table never drops a knot silently: knots without an exact SUF or ρ* are counted."""

from dataclasses import replace

import numpy as np
import pytest

from training.cli.plan import _check_rows
from trajopt.model.equilibrium import static_equilibrium
from trajopt.reports.tables import markdown_table
from trajopt.suf.affine import SufBatchSolver
from trajopt.suf.rho_star import true_suf_of_state
from trajopt.transcription.judge import Judgement
from trajopt.transcription.validation import Validation


def _judgement(robot, states, rho_star: bool) -> Judgement:
    validation = Validation(0.0, 0.0, 0.0, {"q": 0.0, "v": 0.0, "tau": 0.0}, 0.0, 0.0, 0.0)
    affine = tuple(SufBatchSolver(robot).solve_many(states))
    stars = tuple(true_suf_of_state(robot, s, 0.05) for s in states) if rho_star else ()
    return Judgement(validation, tuple(states), affine, stars)


def test_the_table_counts_the_knots_without_an_exact_suf(panda):
    good = static_equilibrium(panda, panda.q_nominal)
    tau = good.tau.copy()
    tau[1] = panda.tau_max[1] + 1.0  # 1 N·m over the limit: no SUF
    bad = replace(good, tau=tau)
    judged = _judgement(panda, [good, bad, good, bad], rho_star=True)
    rows = dict(_check_rows(judged))
    stats = judged.affine_stats
    # min / mean / max of the 2 valid knots (one state solved twice: equal to Clarabel's 1e-4 relative gap)
    assert stats["min"] == pytest.approx(stats["max"], rel=1e-4) and np.isnan(judged.affine[1])
    first = "2 of 4; first: knot 1, invalid_state: torque panda_joint2: \\|tau\\| = 88 > limit 87"
    assert rows["knots without an exact SUF (not in the min / mean / max)"] == first
    assert rows["knots without a certified ρ* (not in the min / mean / max)"] == first
    table = markdown_table(("check", "value"), _check_rows(judged))
    assert all(line.count(" | ") == 1 for line in table.splitlines()[2:])  # the escaped | keeps two cells


def test_no_row_when_every_knot_has_its_suf(panda):
    good = static_equilibrium(panda, panda.q_nominal)
    for rho_star in (True, False):
        names = [name for name, _ in _check_rows(_judgement(panda, [good, good], rho_star))]
        assert "exact SUF min / mean / max [N]" in names
        assert not [n for n in names if n.startswith("knots without")]
