"""The validity tolerance (trajopt/suf/validity.py): as loose as the solvers' feasibility, no looser.

A state outside a pyramid or a torque limit by less than the tolerance (IPOPT's ``constr_viol_tol``
plus its bound relaxation, or 1e-8 of the row's scale) is a state on the boundary: the affine SUF,
ρ* and the vertex bound are finite and equal to those of the state with the margin at 0. A
violation a hundred times the tolerance is still ``invalid_state`` for all three.
"""

from dataclasses import replace

import numpy as np
import pytest

from trajopt.model.equilibrium import static_equilibrium
from trajopt.suf.affine import SufBatchSolver
from trajopt.suf.program import face_margins
from trajopt.suf.rho_star import true_suf_of_state
from trajopt.suf.validity import (
    IPOPT_FEASIBILITY,
    VIOLATION_TOL,
    pyramid_tol,
    state_pyramids,
    state_violations,
    torque_tol,
)
from trajopt.suf.vertex import vertex_suf
from trajopt.transcription.solve import SolveOptions

SUF_REL = 1e-4
"""An accepted affine SUF is within a relative duality gap of 1e-4 of its optimum (``affine.GAP_TOL``)."""


def _with_margin(robot, state, contact: int, face: int, margin: float):
    """``state`` with contact ``contact``'s force moved along the face normal to give that face ``margin``."""
    a = state_pyramids(robot, state)[contact, face]
    lam = state.lam.copy()
    now = -a @ lam[3 * contact : 3 * contact + 3]
    lam[3 * contact : 3 * contact + 3] += (now - margin) * a / (a @ a)
    return replace(state, lam=lam)


def _three_sufs(robot, state):
    return SufBatchSolver(robot).solve(state), true_suf_of_state(robot, state, 0.05), vertex_suf(robot, state)


def test_the_tolerance_is_the_planners_feasibility_tolerance():
    assert SolveOptions().constr_viol_tol == IPOPT_FEASIBILITY and VIOLATION_TOL == 2 * IPOPT_FEASIBILITY


def test_a_force_outside_a_face_within_the_tolerance_gets_the_suf_of_the_face(anymal):
    state = static_equilibrium(anymal, anymal.q_nominal, mu=0.7)
    tol = float(pyramid_tol(state)[0, 0])
    assert tol == pytest.approx(1e-8 * np.linalg.norm(state.lam[:3]))  # ~1e-6 N: the force's scale
    on_face = _with_margin(anymal, state, 0, 0, 0.0)
    inside = _with_margin(anymal, state, 0, 0, -0.5 * tol)
    outside = _with_margin(anymal, state, 0, 0, -100 * tol)
    margins = face_margins(state_pyramids(anymal, inside), inside.lam)
    assert margins[0, 0] == pytest.approx(-0.5 * tol, rel=1e-3) and (margins >= 0).sum() == margins.size - 1
    assert state_violations(anymal, inside) == ()
    exact, near = _three_sufs(anymal, on_face), _three_sufs(anymal, inside)
    assert all(r.ok for r in exact + near), [r.status for r in exact + near]
    assert near[0].rho == pytest.approx(exact[0].rho, rel=2 * SUF_REL)
    assert near[1].lower == pytest.approx(exact[1].lower, abs=0.05)  # ρ*'s certified gap: tol 0.05 N
    assert near[2].rho == pytest.approx(exact[2].rho, rel=1e-6)  # HiGHS simplex: 1e-7 feasibility
    (violation,) = state_violations(anymal, outside)
    assert violation.startswith("friction LF_FOOT +t: outside the pyramid by")
    assert all(r.status == "invalid_state" for r in _three_sufs(anymal, outside))


def test_a_torque_above_its_limit_within_the_tolerance_is_at_the_limit(panda):
    state = static_equilibrium(panda, panda.q_nominal)
    tol = torque_tol(panda)
    assert tol[1] == pytest.approx(1e-8 * panda.tau_max[1])
    for excess, valid in ((0.5, True), (100.0, False)):
        tau = state.tau.copy()
        tau[1] = panda.tau_max[1] + excess * tol[1]
        affine, star, vertex = _three_sufs(panda, replace(state, tau=tau))
        if valid:  # joint 2 at its limit moves the hand: the SUF is 0 (closed form min slack_i / ‖J_e,i‖)
            assert affine.ok and star.ok and vertex.ok
            assert affine.rho == pytest.approx(0.0, abs=1e-9) and star.lower == 0.0
            assert vertex.rho == pytest.approx(0.0, abs=1e-9)
        else:
            assert affine.status == star.status == vertex.status == "invalid_state"
            assert affine.violations[0].startswith("torque panda_joint2: |tau| = 87")
