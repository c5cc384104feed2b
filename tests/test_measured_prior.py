"""A prior sd that is a measurement (the hand-eye step's std of the camera mount) is held as it
is by the evidence loop, which rescales only the tolerances' priors; it survives the model
file."""

from dataclasses import replace

import numpy as np
import pytest

from symcal.errors import ModelError
from symcal.fit.evidence import prior_groups
from symcal.fit.identify import Identification, SolveOptions
from symcal.kinematics.model_toml import load_model, model_to_toml
from symcal.sim.simulate import SimulationSettings, simulate_campaign

MOUNT = {"theta7": 0.01, "d7": 0.05}


def _cell(prior_measured=tuple(MOUNT), tolerances=False):
    m = load_model("tx60")
    m = m.with_identified(list(dict.fromkeys([*m.identified, *MOUNT])))
    prior = {**({n: (0.05 if m.is_angle(n) else 0.2) for n in m.identified} if tolerances
                else {}), **MOUNT}
    return replace(m, prior=prior, prior_measured=prior_measured)


def test_only_measured_priors_solve_as_declared():
    """The default (evidence) solve of a model whose only priors are measured equals the
    fixed-prior solve; treated as tolerances, the evidence rescales them and moves it."""
    m = _cell()
    c = simulate_campaign(m, None, SimulationSettings(seed=3))[0]
    assert prior_groups(m, m.identified) is None
    ev = Identification(m, c).solve()
    fx = Identification(m, c).solve(SolveOptions(prior="fixed"))
    for n in m.identified:
        assert ev.parameters[n]["identified"] == pytest.approx(fx.parameters[n]["identified"],
                                                               abs=1e-9), n
    g = prior_groups(replace(m, prior_measured=()), m.identified)
    assert g is not None and set(g.names) == {"length", "angle"}


def test_measured_priors_beside_tolerances_keep_their_precision():
    m = _cell(tolerances=True)
    names = list(m.identified)
    g = prior_groups(m, names)
    x_to_file = np.ones(len(names))
    P = g.precision([10.0] * len(g.names), x_to_file, len(names))  # any scales
    for n, sd in MOUNT.items():
        assert P[names.index(n)] == pytest.approx(1 / sd ** 2)
    assert P[names.index("a2")] == pytest.approx(1 / 10.0 ** 2)


def test_the_model_file_keeps_them(tmp_path):
    m = _cell(tolerances=True)
    model_to_toml(m, tmp_path / "cell.toml")
    back = load_model(tmp_path / "cell.toml")
    assert back.prior_measured == tuple(MOUNT) and back.prior == pytest.approx(m.prior)
    text = (tmp_path / "cell.toml").read_text().replace('measured = ["theta7", "d7"]',
                                                        'measured = ["a9"]')
    (tmp_path / "bad.toml").write_text(text)
    with pytest.raises(ModelError, match="prior.measured"):
        load_model(tmp_path / "bad.toml")
