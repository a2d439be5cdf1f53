"""dρ/du from the program's duals (envelope theorem) against re-solving at θ ± εu, on random
stances of both robots, and the gradient labels a dataset stores."""

import numpy as np
import pytest

from datagen.run import DatagenConfig, generate
from datagen.storage import read_dataset
from trajopt.model.stances import StanceSamplerConfig, sample_stances
from trajopt.suf.affine import SufBatchSolver
from trajopt.suf.sensitivity import directional_derivatives, parameter_size, perturbed, random_directions


@pytest.mark.parametrize("name", ["anymal_kinova", "panda"])
def test_envelope_derivatives_match_central_differences_of_the_solved_suf(name, request):
    robot = request.getfixturevalue("anymal" if name == "anymal_kinova" else "panda")
    drawn, _ = sample_stances(robot, 14, np.random.default_rng(21), StanceSamplerConfig(lifted_fraction=0.25))
    solver, rng = SufBatchSolver(robot), np.random.default_rng(5)
    checked, matched = 0, 0
    for d in drawn:
        U = random_directions(robot, d.state, rng, 2)
        result, dr = directional_derivatives(solver, d.state, U)
        h = 1e-4
        up = [solver.solve(perturbed(robot, d.state, u, h)) for u in U]
        down = [solver.solve(perturbed(robot, d.state, u, -h)) for u in U]
        for a, b, value in zip(up, down, dr):
            if a.ok and b.ok and result.ok:  # a state at a limit may leave the valid set at ±h
                fd = (a.rho - b.rho) / (2 * h)
                matched += value == pytest.approx(fd, rel=2e-3, abs=2e-3)
                checked += 1
    # at a kink (the active set changes within ±h) the envelope gives a one-sided derivative
    assert checked >= 12 and matched >= 0.85 * checked


def test_directions_are_zero_on_lifted_feet_and_wrong_sizes_are_refused(anymal):
    drawn, _ = sample_stances(anymal, 12, np.random.default_rng(3), StanceSamplerConfig(lifted_fraction=1.0))
    state = next(d.state for d in drawn if len(d.state.contacts) < 4)
    U = random_directions(anymal, state, np.random.default_rng(0), 3)
    assert U.shape == (3, parameter_size(anymal))
    lam = U[:, 2 * anymal.nj :].reshape(3, -1, 3)
    for c, frame in enumerate(anymal.spec.contact_frames):
        assert (np.abs(lam[:, c]).sum() > 0) == (frame in state.contacts)
    with pytest.raises(Exception, match="columns"):
        directional_derivatives(SufBatchSolver(anymal), state, U[:, :-1])


def test_a_dataset_with_gradients_stores_them_and_leaves_old_configs_unchanged(tmp_path):
    cfg = DatagenConfig("panda", "stances", 20, shard_size=10, gradients=2)
    generate(cfg, tmp_path / "g", progress=False)
    df = read_dataset(tmp_path / "g")[0].to_pandas()
    ok = df[df.status.isin(["solved", "almost_solved"])]
    assert len(ok) >= 15 and all(len(v) == 2 for v in ok.grad_rho)
    assert all(len(u) == 2 * 2 * 7 for u in ok.grad_dirs)  # panda: 7 joints, no contacts
    assert "gradients" in cfg.as_dict() and "gradients" not in DatagenConfig("panda", "stances", 20).as_dict()
