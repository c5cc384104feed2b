import numpy as np
import pytest
from hypothesis import HealthCheck, settings

# `pytest --hypothesis-profile=fuzz`: 1,000 examples for every property test
# that does not fix its own count (the reader fuzzing in test_fuzz.py).
settings.register_profile("fuzz", max_examples=1000, deadline=None,
                          suppress_health_check=[HealthCheck.too_slow])

from symcal.kinematics.model_toml import load_model
from symcal.sim.simulate import SimulationSettings, simulate_campaign


@pytest.fixture(scope="session")
def model():
    return load_model("tx60")


@pytest.fixture(scope="session")
def chain(model):
    from symcal.kinematics.chain import Chain
    return Chain(model)


@pytest.fixture(scope="session")
def clean_campaign(model):
    """The paper setting without noise: (campaign, truth)."""
    return simulate_campaign(model, None, SimulationSettings(sigma=0.0, sigma_z=0.0, seed=3))


@pytest.fixture(scope="session")
def clean_identification(model, clean_campaign):
    from symcal.fit.identify import Identification
    return Identification(model, clean_campaign[0])


@pytest.fixture(scope="session")
def noisy_campaign(model):
    """The paper setting, sigma = 0.02 mm: (campaign, truth)."""
    return simulate_campaign(model, None, SimulationSettings(seed=11))


@pytest.fixture(scope="session")
def noisy_result(model, noisy_campaign):
    from symcal.fit.identify import identify
    return identify(model, noisy_campaign[0])


@pytest.fixture
def rng():
    return np.random.default_rng(20261212)
