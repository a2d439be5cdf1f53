"""A surrogate's prediction of a robot's state, and what a surrogate says it is."""

import numpy as np
import pytest

from surrogate.errors import CheckpointMismatch
from trajopt.model.equilibrium import static_equilibrium
from trajopt.transcription.surrogate_binding import load_surrogate, predict_state, state_features


@pytest.fixture(scope="module")
def panda_surrogate(panda):
    return load_surrogate(panda, "checkpoints/panda")


def test_predict_state_computes_the_features_itself(panda, panda_surrogate, panda_stances):
    one = predict_state(panda_surrogate, panda, panda_stances[0])
    many = predict_state(panda_surrogate, panda, panda_stances[:5])
    rows = panda_surrogate.predict(state_features(panda_surrogate, panda, panda_stances[:5]))
    assert isinstance(one, float) and one == pytest.approx(rows[0], abs=1e-12)
    np.testing.assert_allclose(many, rows, atol=1e-12)
    assert np.ptp(many) > 0  # different states, different predictions


def test_predict_state_refuses_another_robots_state(anymal, panda_surrogate):
    state = static_equilibrium(anymal, anymal.q_nominal, None, None, None)
    with pytest.raises(CheckpointMismatch, match="made for panda"):
        predict_state(panda_surrogate, anymal, state)


def test_repr_is_short_and_says_what_it_is(panda_surrogate):
    text = repr(panda_surrogate)
    assert len(text) < 300
    assert "robot='panda'" in text and "target='affine'" in text and "path='checkpoints/panda'" in text
    assert f"members={len(panda_surrogate.members)}" in text and "array(" not in text
