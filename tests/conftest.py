import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
# The suite runs the per-knot functions in CasADi's virtual machine (the same functions, bit-equal
# to the compiled ones: test_knot_cache.py compiles its own, into a temporary cache).
os.environ.setdefault("SUF_KNOT_EVALUATION", "virtual-machine")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from trajopt.model.robots import load_robot  # noqa: E402
from trajopt.model.stances import StanceSamplerConfig, sample_stances  # noqa: E402

try:  # one thread: multi-threaded torch is far slower on these 2-core machines
    import torch

    torch.set_num_threads(1)
except ImportError:  # pragma: no cover
    pass


@pytest.fixture(scope="session")
def anymal():
    return load_robot("anymal_kinova")


@pytest.fixture(scope="session")
def panda():
    return load_robot("panda")


@pytest.fixture(params=["anymal_kinova", "panda"], scope="session")
def any_robot(request):
    return load_robot(request.param)


@pytest.fixture(scope="session")
def anymal_stances(anymal):
    """Random stances: flat and sloped ground, some with a lifted foot, varied mu."""
    cfg = StanceSamplerConfig(lifted_fraction=0.3)
    stances, _ = sample_stances(anymal, 24, np.random.default_rng(1), cfg)
    return [s.state for s in stances]


@pytest.fixture(scope="session")
def panda_stances(panda):
    stances, _ = sample_stances(panda, 30, np.random.default_rng(2), StanceSamplerConfig(joint_noise=1.0))
    return [s.state for s in stances]
