import cvxpy as cp
import numpy as np
import pinocchio as pin
import pytest
from reference import jacobians, pyramid

from surrogate.errors import EquilibriumInfeasible
from trajopt.model.equilibrium import static_equilibrium
from trajopt.suf.validity import violation_tol


def test_forces_balance_gravity_wrench(anymal):
    """Newton–Euler of the whole robot: Σλ = m g and Σ (p_c − com) × λ_c = 0."""
    state = static_equilibrium(anymal, anymal.q_nominal)
    data = anymal.model.createData()
    com = pin.centerOfMass(anymal.model, data, state.q)
    pin.framesForwardKinematics(anymal.model, data, state.q)
    lam = state.lam.reshape(-1, 3)
    np.testing.assert_allclose(lam.sum(axis=0), [0, 0, anymal.total_mass * 9.81], atol=1e-6)
    feet = np.array([data.oMf[anymal.model.getFrameId(f)].translation for f in state.contacts])
    np.testing.assert_allclose(np.cross(feet - com, lam).sum(axis=0), 0, atol=1e-6)


def test_minimum_norm_forces_match_cvxpy(anymal):
    state = static_equilibrium(anymal, anymal.q_nominal, mu=0.4)
    J_s, _ = jacobians(anymal, state.q, state.contacts, anymal.spec.ee_frame)
    g = pin.computeGeneralizedGravity(anymal.model, anymal.model.createData(), state.q)
    lam = cp.Variable(12)
    cons = [J_s[:, :6].T @ lam == g[:6]]
    cons += [pyramid(n, 0.4) @ lam[3 * c : 3 * c + 3] <= 0 for c, n in enumerate(state.normals)]
    cp.Problem(cp.Minimize(cp.sum_squares(lam)), cons).solve(solver=cp.CLARABEL)
    np.testing.assert_allclose(state.lam, lam.value, atol=1e-5)


def test_torques_close_the_equations_of_motion(any_robot):
    state = static_equilibrium(any_robot, any_robot.q_nominal)
    J_s, _ = jacobians(any_robot, state.q, state.contacts, any_robot.spec.ee_frame)
    data = any_robot.model.createData()
    zero = np.zeros(any_robot.model.nv)
    residual = pin.rnea(any_robot.model, data, state.q, zero, zero) - J_s.T @ state.lam
    nb = any_robot.n_base
    np.testing.assert_allclose(residual[:nb], 0, atol=1e-6)
    np.testing.assert_allclose(residual[nb:], state.tau, atol=1e-9)


def test_sloped_normals_keep_forces_in_pyramids(anymal):
    normal = np.array([-np.sin(0.3), 0.0, np.cos(0.3)])
    state = static_equilibrium(anymal, anymal.q_nominal, normals=np.tile(normal, (4, 1)), mu=0.7)
    for c in range(4):
        lam_c = state.lam[3 * c : 3 * c + 3]  # inside to the validity tolerance
        assert np.all(pyramid(normal, 0.7) @ lam_c <= violation_tol(np.linalg.norm(lam_c)))


def test_two_feet_on_one_side_cannot_stand(anymal):
    with pytest.raises(EquilibriumInfeasible, match="LF_FOOT"):
        static_equilibrium(anymal, anymal.q_nominal, contacts=("LF_FOOT", "LH_FOOT"))


def test_closed_form_path_equals_the_qp(anymal):
    from trajopt.model.equilibrium import contact_equilibrium
    from trajopt.model.stances import StanceSamplerConfig, sample_stances

    cfg = StanceSamplerConfig(lifted_fraction=0.3)
    stances, _ = sample_stances(anymal, 20, np.random.default_rng(4), cfg)
    for s in stances:
        st = s.state
        fast = contact_equilibrium(anymal, st.q, None, None, st.contacts, st.mu, st.normals)
        qp = contact_equilibrium(anymal, st.q, None, None, st.contacts, st.mu, st.normals, method="qp")
        assert np.allclose(fast.lam, qp.lam, atol=1e-5) and np.allclose(fast.tau, qp.tau, atol=1e-5)
