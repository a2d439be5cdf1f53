import xml.etree.ElementTree as ET

import numpy as np
import pytest

from surrogate.errors import FrameNotFound, InvalidRobotSpec, UnknownRobot
from trajopt.model.robots import REGISTERED, RobotSpec, load_robot, robots_dir, spec_from_toml

EXAMPLE_TOML = "docs/robot_spec_example.toml"


def urdf_tree(robot):
    return ET.parse(robot.urdf_path).getroot()


def test_registered_robots_have_expected_sizes(anymal, panda):
    assert set(REGISTERED) == {"anymal_kinova", "panda"}
    assert (anymal.model.nq, anymal.model.nv, anymal.nj) == (25, 24, 18)
    assert (panda.model.nq, panda.nj) == (7, 7)
    assert anymal.spec.contact_frames == ("LF_FOOT", "LH_FOOT", "RF_FOOT", "RH_FOOT")


def test_urdf_comes_from_installed_package(any_robot):
    assert any_robot.urdf_path.is_relative_to(robots_dir())
    assert len(any_robot.urdf_sha256) == 64


def test_torque_limits_are_urdf_effort(any_robot):
    effort = {
        j.get("name"): float(j.find("limit").get("effort"))
        for j in urdf_tree(any_robot).iter("joint")
        if j.find("limit") is not None
    }
    expected = [effort[name] for name in any_robot.actuated_joint_names]
    np.testing.assert_array_equal(any_robot.tau_max, expected)


def test_total_mass_is_sum_of_urdf_masses(any_robot):
    masses = [float(m.get("value")) for m in urdf_tree(any_robot).iter("mass")]
    assert any_robot.total_mass == pytest.approx(sum(masses), rel=1e-12)


def test_nominal_is_srdf_state(anymal):
    srdf = robots_dir() / anymal.spec.srdf
    state = next(
        s for s in ET.parse(srdf).getroot().iter("group_state") if s.get("name") == "standing_with_arm_up"
    )
    for joint in state.iter("joint"):
        values = [float(v) for v in joint.get("value").split()]
        if joint.get("name") == "root_joint":
            np.testing.assert_allclose(anymal.q_nominal[:7], values)
        else:
            jid = anymal.model.getJointId(joint.get("name"))
            assert anymal.q_nominal[anymal.model.joints[jid].idx_q] == pytest.approx(values[0])


def test_limb_joints_follow_the_kinematic_chain(anymal):
    for foot in anymal.spec.contact_frames:
        names = {anymal.actuated_joint_names[i] for i in anymal.limb_joints(foot)}
        assert names == {f"{foot[:2]}_{j}" for j in ("HAA", "HFE", "KFE")}
    arm = {anymal.actuated_joint_names[i] for i in anymal.limb_joints(anymal.spec.ee_frame)}
    assert arm == {f"j2s6s200_joint_{k}" for k in range(1, 7)}


def test_unknown_robot_lists_choices():
    with pytest.raises(UnknownRobot, match="anymal_kinova, panda"):
        load_robot("spot")


def test_bad_frame_lists_valid_choices():
    spec = RobotSpec(name="bad", urdf=REGISTERED["panda"].urdf, floating_base=False, ee_frame="gripper")
    with pytest.raises(FrameNotFound, match="valid choices: .*panda_hand_tcp"):
        load_robot(spec)


def test_bad_contact_subset_lists_contacts(anymal):
    with pytest.raises(FrameNotFound, match="LF_FOOT, LH_FOOT"):
        anymal.check_contacts(("LF_FOOT", "LEFT_HAND"))


def test_toml_spec_loads_with_overrides():
    robot = load_robot(EXAMPLE_TOML)
    assert robot.name == "anymal_kinova_weak_arm"
    i = robot.actuated_joint_names.index("j2s6s200_joint_2")
    assert robot.tau_max[i] == 30.0
    assert robot.q_nominal[2] == pytest.approx(0.45)
    jid = robot.model.getJointId("LF_HFE")
    assert robot.q_nominal[robot.model.joints[jid].idx_q] == pytest.approx(0.8)


def test_toml_spec_errors(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('urdf = "x.urdf"\nfloating_base = false\nee_frame = "e"\ncolour = "red"\n')
    with pytest.raises(InvalidRobotSpec, match="unknown keys \\['colour'\\]"):
        spec_from_toml(bad)
    missing = tmp_path / "missing.toml"
    missing.write_text('urdf = "nowhere/x.urdf"\nfloating_base = false\nee_frame = "e"\n')
    with pytest.raises(InvalidRobotSpec, match="not found"):
        load_robot(missing)
    with pytest.raises(InvalidRobotSpec, match="does not exist"):
        load_robot(tmp_path / "absent.toml")
    joint = tmp_path / "joint.toml"
    joint.write_text(
        f'urdf = "{REGISTERED["panda"].urdf}"\nfloating_base = false\nee_frame = "panda_hand"\n'
        "[torque_limits]\nelbow = 3.0\n"
    )
    with pytest.raises(FrameNotFound, match="joint 'elbow'.*panda_joint1"):
        load_robot(joint)
