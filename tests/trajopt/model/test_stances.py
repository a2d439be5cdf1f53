import numpy as np
import pinocchio as pin
from reference import heading, jacobians, pyramid

from trajopt.model.stances import StanceSamplerConfig, sample_stances
from trajopt.suf.validity import violation_tol


def test_stances_are_valid_equilibria(anymal, anymal_stances):
    model = anymal.model
    data = model.createData()
    zero = np.zeros(model.nv)
    lo, hi = model.lowerPositionLimit[7:], model.upperPositionLimit[7:]
    for s in anymal_stances:
        assert np.all((s.q[7:] >= lo) & (s.q[7:] <= hi))
        assert np.all(np.abs(s.tau) <= anymal.tau_max)
        J_s, _ = jacobians(anymal, s.q, s.contacts, anymal.spec.ee_frame)
        residual = pin.rnea(model, data, s.q, zero, zero) - J_s.T @ s.lam
        np.testing.assert_allclose(residual[:6], 0, atol=1e-6)
        np.testing.assert_allclose(residual[6:], s.tau, atol=1e-9)
        for c, normal in enumerate(s.normals):
            lam_c = s.lam[3 * c : 3 * c + 3]  # inside to the validity tolerance
            assert np.all(pyramid(normal, s.mu, heading(s.q)) @ lam_c <= violation_tol(np.linalg.norm(lam_c)))


def test_feet_in_contact_lie_on_the_ground_plane(anymal):
    cfg = StanceSamplerConfig(sloped_fraction=1.0, lifted_fraction=0.5)
    stances, stats = sample_stances(anymal, 10, np.random.default_rng(5), cfg)
    assert stats.kept == 10
    data = anymal.model.createData()
    for s in stances:
        pin.framesForwardKinematics(anymal.model, data, s.state.q)
        n = s.state.normals[0]
        assert 0 < s.slope_deg <= 30
        np.testing.assert_allclose(n[2], np.cos(np.deg2rad(s.slope_deg)), atol=1e-12)
        for foot in anymal.spec.contact_frames:
            height = n @ data.oMf[anymal.model.getFrameId(foot)].translation
            expected = 0.0 if foot in s.state.contacts else cfg.foot_lift
            assert abs(height - expected) < 1e-6
    assert any(len(s.state.contacts) == 3 for s in stances)


def test_sampler_is_deterministic(any_robot):
    a, _ = sample_stances(any_robot, 5, np.random.default_rng(7))
    b, _ = sample_stances(any_robot, 5, np.random.default_rng(7))
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x.state.q, y.state.q)
        np.testing.assert_array_equal(x.state.lam, y.state.lam)
