"""The affine SUF against its independent oracles (DESIGN §3)."""

import cvxpy as cp
import numpy as np
import pinocchio as pin
import pytest
from accuracy import SUF_RTOL, TWO_SUF_RTOL
from reference import cvxpy_suf, heading, jacobians, pyramid, support_lp

from surrogate.errors import FrameNotFound, InvalidState
from trajopt.model.equilibrium import static_equilibrium
from trajopt.model.friction import pyramid_rows, tangent_basis
from trajopt.model.state import make_state
from trajopt.suf.affine import SufBatchSolver, affine_suf, fixed_base_closed_form
from trajopt.suf.limb_lock import limb_lock_analysis
from trajopt.suf.program import assemble_matrix, compile_structure, make_structure


def test_nominal_anymal_suf_is_43_8_newtons(anymal):
    state = static_equilibrium(anymal, anymal.q_nominal, mu=0.7)
    result = affine_suf(anymal, state.q, state.tau, state.lam, mu=0.7)
    assert result.status == "solved"
    assert result.rho == pytest.approx(43.8, abs=0.05)
    assert result.primal_residual < 1e-8 and result.iterations > 0


def test_closed_form_on_random_arm_states(panda):
    rng = np.random.default_rng(3)
    solver = SufBatchSolver(panda)
    for _ in range(50):
        q = pin.randomConfiguration(panda.model)
        tau = rng.uniform(-0.9, 0.9) * panda.tau_max * rng.uniform(0, 1, panda.nj)
        result = solver.solve(make_state(panda, q, tau))
        assert result.ok
        assert result.rho == pytest.approx(fixed_base_closed_form(panda, q, tau), rel=SUF_RTOL)


def test_matches_cvxpy_on_random_quadruped_states(anymal, anymal_stances):
    solver = SufBatchSolver(anymal)
    assert any(len(s.contacts) == 3 for s in anymal_stances)
    assert any(abs(s.normals[0][2] - 1) > 1e-3 for s in anymal_stances)
    for state in anymal_stances:
        result = solver.solve(state)
        assert result.ok, result.status
        assert result.rho == pytest.approx(cvxpy_suf(anymal, state), rel=TWO_SUF_RTOL)


def test_matches_cvxpy_with_another_conic_solver(anymal):
    state = static_equilibrium(anymal, anymal.q_nominal)
    rho_scs = cvxpy_suf(anymal, state, solver=cp.SCS, eps_abs=1e-10, eps_rel=1e-10, max_iters=200_000)
    assert affine_suf(anymal, state.q, state.tau, state.lam).rho == pytest.approx(rho_scs, rel=TWO_SUF_RTOL)


def test_brute_force_support_never_below_rho(any_robot, anymal_stances, panda_stances):
    states = anymal_stances[:5] if any_robot.spec.floating_base else panda_stances[:5]
    rng = np.random.default_rng(4)
    solver = SufBatchSolver(any_robot)
    for state in states:
        rho = solver.solve(state).rho
        u = rng.normal(size=(60, 3))
        support = [support_lp(any_robot, state, d / np.linalg.norm(d)) for d in u]
        assert min(support) >= rho - 1e-6


def test_gains_reject_rho_from_1000_directions(any_robot, anymal_stances, panda_stances):
    state = (anymal_stances if any_robot.spec.floating_base else panda_stances)[0]
    result = SufBatchSolver(any_robot).solve(state)
    J_s, J_e = jacobians(any_robot, state.q, state.contacts, any_robot.spec.ee_frame)
    nb = any_robot.n_base
    u = np.random.default_rng(5).normal(size=(1000, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    f = result.rho * u
    d_lam = f @ result.K_lambda.T  # (1000, 3 n_c)
    d_tau = f @ result.K_tau.T
    generalised = d_lam @ J_s + f @ J_e
    generalised[:, nb:] += d_tau
    assert np.abs(generalised).max() < 1e-6
    assert np.all(np.abs(state.tau + d_tau) <= any_robot.tau_max + 1e-6)
    for c in range(len(state.contacts)):
        lam_c = state.lam[3 * c : 3 * c + 3] + d_lam[:, 3 * c : 3 * c + 3]
        assert np.all(
            lam_c @ pyramid(state.normals[c], state.mu, heading(state.q, any_robot.spec.floating_base)).T
            <= 1e-6
        )


def test_batch_equals_single_solves(anymal, anymal_stances):
    batch = SufBatchSolver(anymal).solve_many(anymal_stances[:8])
    for state, result in zip(anymal_stances[:8], batch):
        single = affine_suf(anymal, state.q, state.tau, state.lam, state.contacts, state.mu, state.normals)
        assert result.rho == pytest.approx(single.rho, rel=TWO_SUF_RTOL)  # kept vs fresh: two solves


def test_compiled_gather_reproduces_dense_assembly(anymal, anymal_stances):
    state = anymal_stances[0]
    limbs = [anymal.limb_joints(c) for c in state.contacts]
    arm = anymal.limb_joints(anymal.spec.ee_frame)
    s = make_structure(6, state.contacts, anymal.actuated_joint_names, limbs, arm)
    compiled = compile_structure(s, limbs, arm)
    J_s, J_e = jacobians(anymal, state.q, state.contacts, anymal.spec.ee_frame)
    pyr = np.array([pyramid_rows(n, state.mu) for n in state.normals])
    dense = assemble_matrix(s, J_s, J_e, pyr)
    import scipy.sparse as sp

    A = sp.csc_matrix(
        (compiled.matrix_data(J_s, J_e, pyr), compiled.rows, compiled.indptr), shape=compiled.shape
    )
    np.testing.assert_array_equal(A.toarray(), dense)
    nc = len(state.contacts)
    assert s.linear_joints == arm and len(s.soc_joints) == 3 * nc
    assert s.n_rows == 18 + (1 + 6) + 4 * (3 * nc + 4 * nc) and s.n_x == 1 + 9 * nc


def test_friction_monotone_in_mu(anymal):
    state = static_equilibrium(anymal, anymal.q_nominal, mu=0.5)
    rhos = [affine_suf(anymal, state.q, state.tau, state.lam, mu=mu).rho for mu in (0.5, 0.7, 1.0, 2.0)]
    assert all(a <= b * (1 + TWO_SUF_RTOL) for a, b in zip(rhos, rhos[1:]))  # equal where μ does not bind
    assert rhos[-1] > rhos[0]


def test_base_yaw_and_translation_do_not_change_flat_ground_suf(anymal, anymal_stances):
    state = next(s for s in anymal_stances if abs(s.normals[0][2] - 1) < 1e-12)
    yaw = pin.SE3(pin.utils.rotate("z", 0.9), np.array([0.3, -0.2, 0.0]))
    base = pin.XYZQUATToSE3(state.q[:7])
    q = state.q.copy()
    q[:7] = pin.SE3ToXYZQUAT(yaw * base)
    lam = (state.lam.reshape(-1, 3) @ yaw.rotation.T).ravel()
    rotated = affine_suf(anymal, q, state.tau, lam, state.contacts, state.mu, state.normals)
    assert rotated.rho == pytest.approx(SufBatchSolver(anymal).solve(state).rho, rel=TWO_SUF_RTOL)


def test_limb_lock_never_raises_suf(anymal, anymal_stances):
    solver = SufBatchSolver(anymal)
    state = anymal_stances[0]
    full = solver.solve(state).rho
    locks = limb_lock_analysis(solver, state)
    assert [lk.contact for lk in locks] == list(state.contacts)
    for lock in locks:
        assert lock.status == "solved" and lock.rho <= full * (1 + TWO_SUF_RTOL)  # equal if the lock is free
        locked = solver.solve(state, locked=(lock.contact,))
        c = state.contacts.index(lock.contact)
        scale = max(1.0, np.abs(locked.K_lambda_bar).max())  # zero-cone rows: tol_feas 1e-8 relative
        assert np.abs(locked.K_lambda_bar[3 * c : 3 * c + 3]).max() < 1e-8 * scale
        legs = list(anymal.limb_joints(lock.contact))
        assert np.abs(locked.K_tau_bar[legs]).max() < 1e-8 * scale


def test_suf_at_another_frame_matches_cvxpy(anymal):
    state = static_equilibrium(anymal, anymal.q_nominal)
    for frame in ("base", "LF_KFE", anymal.spec.ee_frame):
        result = affine_suf(anymal, state.q, state.tau, state.lam, frame=frame)
        assert result.frame == frame
        assert result.rho == pytest.approx(cvxpy_suf(anymal, state, frame=frame), rel=TWO_SUF_RTOL)


def test_ellipsoid_shape_scales_the_radius(any_robot):
    state = static_equilibrium(any_robot, any_robot.q_nominal)
    ball = affine_suf(any_robot, state.q, state.tau, state.lam).rho
    twice = affine_suf(any_robot, state.q, state.tau, state.lam, shape=2 * np.eye(3)).rho
    assert twice == pytest.approx(ball / 2, rel=TWO_SUF_RTOL)


def test_invalid_states_are_reported(anymal):
    state = static_equilibrium(anymal, anymal.q_nominal)
    tau = state.tau.copy()
    tau[3] = anymal.tau_max[3] + 1.0
    over = affine_suf(anymal, state.q, tau, state.lam)
    assert over.status == "invalid_state" and np.isnan(over.rho) and not over.ok
    assert "torque LH_HAA" in over.violations[0]
    lam = state.lam.copy()
    lam[0] = 0.9 * lam[2]  # tangential force beyond mu / sqrt(2) of the normal
    slipping = affine_suf(anymal, state.q, state.tau, lam)
    assert slipping.status == "invalid_state" and "friction LF_FOOT +t" in slipping.violations[0]


@pytest.mark.parametrize("field", ["q", "tau", "lam"])
def test_nan_and_shape_errors_raise(anymal, field):
    state = static_equilibrium(anymal, anymal.q_nominal)
    values = {"q": state.q.copy(), "tau": state.tau.copy(), "lam": state.lam.copy()}
    values[field][0] = np.nan
    with pytest.raises(InvalidState, match=f"{field} has non-finite"):
        affine_suf(anymal, **values)
    values[field] = values[field][1:]
    with pytest.raises(InvalidState, match=f"{field} has shape"):
        affine_suf(anymal, **values)


def test_other_bad_inputs_raise(anymal):
    state = static_equilibrium(anymal, anymal.q_nominal)
    q = state.q.copy()
    q[3:7] *= 2
    with pytest.raises(InvalidState, match="quaternion"):
        affine_suf(anymal, q, state.tau, state.lam)
    with pytest.raises(FrameNotFound, match="contact frame 'NOSE'"):
        affine_suf(anymal, state.q, state.tau, state.lam[:9], contacts=("LF_FOOT", "LH_FOOT", "NOSE"))
    with pytest.raises(InvalidState, match="mu"):
        affine_suf(anymal, state.q, state.tau, state.lam, mu=-1)


def test_tangent_basis_is_right_handed():
    for n in ([0, 0, 1], [0.3, -0.2, 0.9], [1, 0, 0]):
        R = tangent_basis(np.array(n, float))
        np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
        assert np.linalg.det(R) == pytest.approx(1.0)
        for ref in ([1.0, 0, 0], [0.6, 0.8, 0]):
            np.testing.assert_allclose(
                pyramid_rows(np.array(n, float), 0.6, np.array(ref)),
                pyramid(np.array(n, float), 0.6, ref),
                atol=1e-12,
            )


def test_vectorised_pyramids_match_single_rows():
    from trajopt.model.friction import contact_pyramids

    rng = np.random.default_rng(9)
    normals = np.vstack([rng.normal(size=(4, 3)) + [0, 0, 2], [[1.0, 0, 0]]])
    q = np.r_[0, 0, 0, pin.Quaternion(pin.utils.rotate("z", 0.7)).coeffs(), np.zeros(3)]
    ref = pin.utils.rotate("z", 0.7)[:, 0]
    expected = [pyramid_rows(n, 0.8, ref) for n in normals]
    np.testing.assert_allclose(contact_pyramids(q, True, normals, 0.8), expected, atol=1e-12)


def test_states_with_zero_margin_cones_solve(anymal):
    """Unloaded feet and forces on a pyramid face give cones with no interior (PIN_TOL)."""
    from trajopt.model.stances import sample_stances
    from trajopt.suf.affine import PIN_TOL
    from trajopt.suf.validity import state_pyramids

    stances, _ = sample_stances(anymal, 40, np.random.default_rng(0))
    solver = SufBatchSolver(anymal)
    degenerate = []
    for st in (s.state for s in stances):
        margins = -np.einsum("cfk,ck->cf", state_pyramids(anymal, st), st.lam.reshape(-1, 3))
        if margins.min() <= PIN_TOL:
            degenerate.append(st)
    assert len(degenerate) >= 3
    compared = 0
    for st in degenerate:
        result = solver.solve(st)
        assert result.ok, result.status
        try:
            reference = cvxpy_suf(anymal, st)
        except AssertionError:  # cvxpy reports optimal_inaccurate on some of these
            continue
        assert result.rho == pytest.approx(reference, rel=TWO_SUF_RTOL)
        compared += 1
    assert compared >= 2


def test_statuses_mean_the_same_on_a_robot_nobody_tuned_for(tmp_path):
    """On B1 + Z1 Clarabel stops at its gap floor (AlmostSolved) on many stances; the answer is
    certified feasible and within 1e-4 of the optimum, which is what `solved` says here."""
    spec = tmp_path / "b1z1.toml"
    lines = [
        'name = "b1_z1"',
        'urdf = "b1_description/urdf/b1-z1.urdf"',
        'srdf = "b1_description/srdf/b1-z1.srdf"',
        'srdf_state = "standing_with_arm_up"',
        "floating_base = true",
        'ee_frame = "link06"',
        'contact_frames = ["FL_foot", "FR_foot", "RL_foot", "RR_foot"]',
        'locked_joints = ["jointGripper"]',
    ]
    spec.write_text("\n".join(lines) + "\n")
    from trajopt.model.robots import load_robot
    from trajopt.model.stances import StanceSamplerConfig, sample_stances

    robot = load_robot(spec)
    stances, _ = sample_stances(
        robot, 12, np.random.default_rng(3), StanceSamplerConfig(lifted_fraction=0.25)
    )
    solver = SufBatchSolver(robot)
    for st in (s.state for s in stances):
        result = solver.solve(st)
        assert result.status == "solved", (result.solver_status, result.duality_gap)
        assert result.duality_gap <= 1e-4 * result.rho
        try:
            reference = cvxpy_suf(robot, st)
        except AssertionError:
            continue
        assert result.rho == pytest.approx(reference, rel=TWO_SUF_RTOL)
