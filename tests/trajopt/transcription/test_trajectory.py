"""The Trajectory value, its npz file, the stance map, and the objective registry."""

import numpy as np
import pytest

from surrogate.errors import BadTrajectory, InvalidTask
from trajopt.model.contacts import AllContacts, gather_forces, scatter_forces, stance_rows
from trajopt.transcription.objectives import get_objective, objective_names, registry
from trajopt.transcription.trajectory import FORMAT, Trajectory


def _trajectory(robot, rng, knots=4):
    contacts = robot.spec.contact_frames
    nc = len(contacts)
    stance = np.ones((knots - 1, nc), bool)
    if nc:
        stance[-1, 1] = False  # one foot swings on the last interval
    lam = rng.normal(size=(knots - 1, 3 * nc)) * np.repeat(stance, 3, axis=1)
    q = np.tile(robot.q_nominal, (knots, 1))
    return Trajectory(robot.name, contacts, 0.1, q, np.zeros((knots, robot.model.nv)),
                      rng.normal(size=(knots - 1, robot.nj)), lam, stance,
                      np.tile([0.0, 0.0, 1.0], (knots - 1, nc, 1)), 0.7, "t", "torque")  # fmt: skip


def test_npz_round_trip_keeps_every_array_and_result(any_robot, tmp_path):
    traj = _trajectory(any_robot, np.random.default_rng(0)).with_results(suf=np.arange(3.0))
    back = Trajectory.from_npz(traj.to_npz(tmp_path / "trajectory.npz"))
    for name in ("q", "v", "tau", "lam", "stance", "normals"):
        np.testing.assert_array_equal(getattr(back, name), getattr(traj, name))
    assert (back.robot, back.contacts, back.step, back.mu, back.task) == (
        traj.robot,
        traj.contacts,
        0.1,
        0.7,
        "t",
    )
    np.testing.assert_array_equal(back.results["suf"], np.arange(3.0))
    np.testing.assert_allclose(back.t, [0.0, 0.1, 0.2, 0.3])


def test_an_old_or_inconsistent_file_is_refused(tmp_path, anymal):
    np.savez(tmp_path / "old.npz", t=np.zeros(3), q=np.zeros((3, 25)))
    with pytest.raises(BadTrajectory, match=f"expected {FORMAT}"):
        Trajectory.from_npz(tmp_path / "old.npz")
    traj = _trajectory(anymal, np.random.default_rng(1))
    with pytest.raises(BadTrajectory, match="rows"):
        Trajectory(**{**traj.__dict__, "tau": traj.tau[:-1]})


def test_knot_states_carry_the_stance_forces_only(anymal):
    traj = _trajectory(anymal, np.random.default_rng(2))
    last = traj.state(anymal, traj.knots - 2)
    assert last.contacts == tuple(c for i, c in enumerate(anymal.spec.contact_frames) if i != 1)
    kept = [i for i in range(4) if i != 1]
    np.testing.assert_array_equal(last.lam, traj.lam[-1].reshape(4, 3)[kept].ravel())
    assert traj.knot(traj.knots - 1).tau is None and traj.knot(0).stance == anymal.spec.contact_frames


def test_stance_map_round_trips():
    frames = ("A", "B", "C")
    assert stance_rows(frames, ("A", "C")) == [0, 1, 2, 6, 7, 8]
    lam = np.arange(6.0)
    full = scatter_forces(frames, ("A", "C"), lam)
    np.testing.assert_array_equal(full, [0, 1, 2, 0, 0, 0, 3, 4, 5])
    np.testing.assert_array_equal(gather_forces(frames, ("A", "C"), full), lam)
    layout = AllContacts(full, np.array([True, False, True]), np.tile([0, 0, 1.0], (3, 1)))
    assert layout.stance(frames) == ("A", "C")
    np.testing.assert_array_equal(layout.stance_forces(frames), lam)


def test_the_registry_names_every_objective_with_its_chain():
    assert objective_names() == ("feasible", "torque", "force-polytope", "manipulability", "residual-torque",
                               "suf-exact", "suf-surrogate", "suf-vertex")  # fmt: skip
    for objective in registry().values():
        assert all(step in registry() for step in objective.chain)
    assert get_objective("suf-surrogate").needs_checkpoint and not get_objective("suf-exact").needs_checkpoint
    with pytest.raises(InvalidTask, match="feasible, torque, force-polytope, manipulability"):
        get_objective("fastest")
