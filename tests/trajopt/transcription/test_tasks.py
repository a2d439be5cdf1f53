"""Tasks written for ANYmal run on another quadruped: swing feet are mapped by base-frame quadrant."""

import pytest

from surrogate.errors import InvalidTask
from trajopt.model.robots import load_robot
from trajopt.transcription.tasks import get_task


def _spec(tmp_path, contacts):
    spec = tmp_path / "b1z1.toml"
    spec.write_text("\n".join([
        'name = "b1_z1"', 'urdf = "b1_description/urdf/b1-z1.urdf"',
        'srdf = "b1_description/srdf/b1-z1.srdf"',
        'srdf_state = "standing_with_arm_up"', "floating_base = true", 'ee_frame = "link06"',
        f"contact_frames = {contacts}", 'locked_joints = ["jointGripper"]',
    ]) + "\n")  # fmt: skip
    return load_robot(spec)


def test_a_swing_foot_is_the_robots_foot_in_the_same_quadrant(tmp_path, anymal):
    robot = _spec(tmp_path, '["FL_foot", "FR_foot", "RL_foot", "RR_foot"]')
    task = get_task("leg-lift")
    assert task.for_robot(anymal) is task  # its own robot: unchanged
    mapped = task.for_robot(robot)
    assert mapped.swing == (("RL_foot", 0.5),)  # left hind
    assert mapped.stance(robot, task.knots - 1) == ("FL_foot", "FR_foot", "RR_foot")


def test_no_foot_in_the_quadrant_is_refused(tmp_path):
    robot = _spec(tmp_path, '["FL_foot", "FR_foot", "RR_foot"]')
    with pytest.raises(InvalidTask, match="0 contact frames in its quadrant"):
        get_task("leg-lift").for_robot(robot)
