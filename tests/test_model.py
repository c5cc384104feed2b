import numpy as np
import pytest

from symcal.errors import InputError, ModelError
from symcal.kinematics.bounds_toml import bounds_from_specs, bounds_from_toml
from symcal.kinematics.model_toml import model_from_toml, model_to_toml

TX60_IDENTIFIED = ("a1 alpha1 theta2 a2 alpha2 beta2 theta3 d3 a3 alpha3 theta4 d4 a4 alpha4 "
                   "theta5 d5 a5 alpha5 theta7 a7 alpha7 beta7").split()


def test_tx60_matches_table1(model):
    assert model.n_joints == 6
    assert list(model.identified) == TX60_IDENTIFIED
    expected = {"alpha1": -90, "theta2": -90, "a2": 290, "theta3": 90, "d3": 20, "alpha3": 90,
                "d4": 310, "alpha4": -90, "alpha5": 90, "d6": 70, "theta7": 70,
                "a7": -63.5121, "d7": 0}
    for name, value in expected.items():
        assert model.value(name) == value
    np.testing.assert_array_equal(model.limits[:, 1], [180, 127.5, 142.5, 270, 132.5, 270])
    assert model.limits[4, 0] == -121


def test_bounds_defaults_and_overrides(model):
    lo, hi = model.bounds()
    k = model.identified.index("a2")
    assert (lo[k], hi[k]) == (-5.0, 5.0)
    assert hi[model.identified.index("alpha2")] == 2.0
    m2 = model.with_bounds(bounds_from_specs(["a2=-3:1.5"], model))
    lo2, hi2 = m2.bounds()
    assert (lo2[k], hi2[k]) == (-3.0, 1.5)
    assert model.bounds()[0][k] == -5.0  # the original is unchanged


@pytest.mark.parametrize("spec, match", [
    ("a2=3:-3", "LOWER <= 0 <= UPPER"), ("a2", "NAME=LOWER:UPPER"),
    ("d2=-1:1", "'d2' is not a parameter this model identifies \\(identified: a1 alpha1"),
    ("zz=1:2", "'zz' is not a parameter .*names are theta.d.a.alpha.beta followed by 1..7; "
               "identified: a1"),
    ("zz9=-1:1", "not a parameter"), ("a2=-1:x", "must be numbers")])
def test_bad_bound_specs(model, spec, match):
    with pytest.raises(InputError, match=match):
        bounds_from_specs([spec], model)


def test_toml_roundtrip(model, tmp_path):
    m = model.with_deviations({"a2": 0.25, "theta5": -0.1}).with_bounds({"d4": (-1.0, 2.0)})
    model_to_toml(m, tmp_path / "m.toml", header="test header")
    back = model_from_toml(tmp_path / "m.toml")
    np.testing.assert_array_equal(back.nominal, m.nominal)
    np.testing.assert_array_equal(back.limits, m.limits)
    assert back.identified == m.identified
    assert back.bound_overrides == {"d4": (-1.0, 2.0)}


BAD_MODELS = [
    ("name = [unclosed", "malformed TOML"),
    ("name = 'x'\n[tool]\ntheta=0\nd=0\na=0\nalpha=0\nbeta=0\n", "link: expected at least one"),
    ("[[link]]\ntheta=0\nd=0\na=0\nalpha=0\nlimits=[-1,1]\n[tool]\ntheta=0\nd=0\na=0\nalpha=0\nbeta=0\n",
     "link[1].beta: missing key"),
    ("[[link]]\ntheta='zero'\nd=0\na=0\nalpha=0\nbeta=0\nlimits=[-1,1]\n[tool]\ntheta=0\nd=0\na=0\nalpha=0\nbeta=0\n",
     "link[1].theta: expected a number"),
    ("[[link]]\ntheta=0\nd=0\na=0\nalpha=0\nbeta=0\nlimits=[1,-1]\n[tool]\ntheta=0\nd=0\na=0\nalpha=0\nbeta=0\n",
     "link[1].limits: lower limit"),
    ("[[link]]\ntheta=0\nd=0\na=0\nalpha=0\nbeta=0\nlimits=[-1,1]\nidentify=['q']\n[tool]\ntheta=0\nd=0\na=0\nalpha=0\nbeta=0\n",
     "link[1].identify: unknown parameter kind"),
    ("[[link]]\ntheta=0\nd=0\na=0\nalpha=0\nbeta=0\nlimits=[-1,1]\nwhat=1\n[tool]\ntheta=0\nd=0\na=0\nalpha=0\nbeta=0\n",
     "link[1].what: unknown key"),
    ("[[link]]\ntheta=0\nd=0\na=0\nalpha=0\nbeta=0\nlimits=[-1,1]\n", "tool: missing"),
    ("[[link]]\ntheta=0\nd=0\na=0\nalpha=0\nbeta=0\nlimits=[-1,1]\nidentify=['a']\n[tool]\ntheta=0\nd=0\na=0\nalpha=0\nbeta=0\n[bounds]\nlength=-1\n",
     "bounds.length: expected a positive"),
]


@pytest.mark.parametrize("text, match", BAD_MODELS)
def test_bad_model_files_name_file_and_key(tmp_path, text, match):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ModelError) as exc:
        model_from_toml(path)
    assert str(path) in str(exc.value)
    assert match in str(exc.value)


def test_binary_model_file(tmp_path):
    path = tmp_path / "bin.toml"
    path.write_bytes(b"\xff\xfe\x00\x01garbage")
    with pytest.raises(ModelError, match="not UTF-8"):
        model_from_toml(path)


def test_bounds_file(model, tmp_path):
    path = tmp_path / "b.toml"
    path.write_text("[bounds]\nlength = 1.0\nangle = 0.5\n[bounds.parameter]\na2 = [-2.0, 3.0]\n")
    m = bounds_from_toml(path, model)
    lo, hi = m.bounds()
    assert (lo[m.identified.index("a2")], hi[m.identified.index("a2")]) == (-2.0, 3.0)
    assert hi[m.identified.index("d4")] == 1.0 and hi[m.identified.index("theta4")] == 0.5
    path.write_text("[bounds.parameter]\nd2 = [-1.0, 1.0]\n")
    with pytest.raises(ModelError, match="bounds.parameter.d2"):
        bounds_from_toml(path, model)


def test_import_symcal_is_light():
    import subprocess
    import sys
    code = ("import sys, symcal; bad = [m for m in ('casadi', 'cv2', 'cvxpy', 'matplotlib', "
            "'scipy') if m in sys.modules]; print(','.join(bad))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""


def test_unknown_model_lists_the_builtins():
    from symcal.errors import ModelError
    from symcal.kinematics.model_toml import load_model
    with pytest.raises(ModelError, match=r"tx70: no such file, and not a built-in model \(built-in: tx60"):
        load_model("tx70")


def test_model_name_with_quotes_round_trips(model, tmp_path):
    from dataclasses import replace
    m = replace(model, name='Robot "A" \\ 2')
    model_to_toml(m, tmp_path / "q.toml")
    assert model_from_toml(tmp_path / "q.toml").name == 'Robot "A" \\ 2'
