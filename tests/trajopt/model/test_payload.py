"""A payload at the EE frame (robot spec option): dynamics against an independent lever-arm computation."""

import dataclasses

import numpy as np
import pinocchio as pin
import pytest

from surrogate.errors import InvalidRobotSpec
from tests.reference import jacobians
from trajopt.model.robot_spec import Payload, RobotSpec, spec_from_toml
from trajopt.model.robots import REGISTERED, load_robot
from trajopt.model.symbolic import SymbolicRobot


@pytest.fixture(scope="module")
def loaded():
    payload = Payload(2.0, radius=0.04, length=0.1, offset=(0.0, 0.0, 0.05))
    spec = dataclasses.replace(REGISTERED["panda"], name="panda-2kg", payload=payload)
    return load_robot("panda"), load_robot(spec)


def test_gravity_grows_by_the_payload_weight_through_the_ee_jacobian(loaded):
    plain, heavy = loaded
    assert heavy.total_mass == pytest.approx(plain.total_mass + 2.0)
    for _ in range(4):
        q = pin.randomConfiguration(plain.model)
        g0 = pin.computeGeneralizedGravity(plain.model, plain.model.createData(), q)
        g1 = pin.computeGeneralizedGravity(heavy.model, heavy.model.createData(), q)
        # the payload's centre: 5 cm along the EE frame's z axis; its weight acts there
        data = plain.model.createData()
        pin.framesForwardKinematics(plain.model, data, q)
        ee = data.oMf[plain.model.getFrameId(plain.spec.ee_frame)]
        centre = ee.act(np.array([0.0, 0.0, 0.05]))
        J = pin.computeFrameJacobian(plain.model, data, q, plain.model.getFrameId(plain.spec.ee_frame),
                                     pin.LOCAL_WORLD_ALIGNED)  # fmt: skip
        J_centre = J[:3] - pin.skew(centre - ee.translation) @ J[3:]
        np.testing.assert_allclose(g1 - g0, J_centre.T @ np.array([0, 0, 2.0 * 9.81]), atol=1e-9)
    _, J_e = jacobians(heavy, heavy.q_nominal, (), heavy.spec.ee_frame)
    assert J_e.shape == (3, 7)  # the EE frame is unchanged


def test_symbolic_dynamics_see_the_payload(loaded):
    _, heavy = loaded
    rnea = SymbolicRobot(heavy).function("rnea")
    rng = np.random.default_rng(1)
    q, v, a = pin.randomConfiguration(heavy.model), rng.normal(size=7), rng.normal(size=7)
    expected = pin.rnea(heavy.model, heavy.model.createData(), q, v, a)
    np.testing.assert_allclose(np.array(rnea(q, v, a)).ravel(), expected, atol=1e-9)


def test_payload_from_toml_and_its_errors(tmp_path):
    spec = tmp_path / "p.toml"
    spec.write_text('urdf = "panda_description/urdf/panda.urdf"\nfloating_base = false\n'
                    'ee_frame = "panda_hand_tcp"\n'
                    'locked_joints = ["panda_finger_joint1", "panda_finger_joint2"]\n'
                    "[payload]\nmass = 2.0\nradius = 0.03\n")  # fmt: skip
    read = spec_from_toml(spec)
    assert read.payload == Payload(2.0, radius=0.03)
    assert RobotSpec.from_dict(read.as_dict()) == read
    with pytest.raises(InvalidRobotSpec, match="payload mass must be a number > 0"):
        Payload(0.0)
    with pytest.raises(InvalidRobotSpec, match="payload must be a table with mass"):
        RobotSpec.from_dict({**read.as_dict(), "payload": {"weight": 2}})
