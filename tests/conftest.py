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


def execute_verify_plan(plan, measured, chain, true_p) -> set:
    """The real robot of a test: it executes every row of a ``verify --plan-moves`` file with
    the true parameters, and its readings (moved lengths, tool positions) are written to
    `measured`. Returns the configuration rows' branch labels."""
    import csv
    from pathlib import Path

    lines = Path(plan).read_text().splitlines()
    comments = [x for x in lines if x.startswith("#")]
    rows = list(csv.reader([x for x in lines if not x.startswith("#")]))
    header, body = rows[0], rows[1:]
    h = {c: i for i, c in enumerate(header)}
    qcols = [h[f"q{i}"] for i in range(1, chain.n_joints + 1)]
    starts, branches = {}, set()
    for r in body:
        P = chain.tool_pose(np.array([[float(r[c]) for c in qcols]]), true_p)[0, :3, 3]
        if r[h["protocol"]] == "gauge":
            key = (r[h["model"]], r[h["id"]])
            if r[h["point"]] == "start":
                starts[key] = P
            else:
                r[h["measured_length"]] = repr(float(np.linalg.norm(P - starts[key])))
        else:
            branches.add(r[h["point"]])
            r[h["measured_x"]], r[h["measured_y"]], r[h["measured_z"]] = map(repr, map(float, P))
    with open(measured, "w", newline="") as fh:
        fh.write("\n".join(comments) + "\n")
        csv.writer(fh, lineterminator="\n").writerows([header] + body)
    return branches
