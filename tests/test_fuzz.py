"""Every reader, fed random bytes and mutated valid files, raises only symcal's input errors.

The default test run draws hypothesis' default 100 examples per reader. The
``fuzz`` profile (registered in ``conftest.py``) draws 1,000 each::

    pytest tests/test_fuzz.py --hypothesis-profile=fuzz
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from symcal.errors import SymcalError

_TMP = Path(tempfile.mkdtemp(prefix="symcal-fuzz-"))


@st.composite
def mutated(draw, valid: bytes):
    """A valid file with a few random edits: deletions, insertions, replacements, truncation."""
    data = bytearray(valid)
    for _ in range(draw(st.integers(1, 4))):
        op = draw(st.sampled_from(["delete", "insert", "replace", "truncate", "duplicate"]))
        i = draw(st.integers(0, max(0, len(data) - 1)))
        if op == "delete":
            del data[i:i + draw(st.integers(1, 20))]
        elif op == "insert":
            data[i:i] = draw(st.one_of(
                st.binary(min_size=1, max_size=8),
                st.sampled_from([b",", b"\n", b"nan", b"inf", b"-", b"1e999", b"\"", b"[", b"]",
                                 b"{", b"}", b"=", b":", b"#", b"\x00", b"\xff", b"1", b"0"])))
        elif op == "replace" and data:
            data[i] = draw(st.integers(0, 255))
        elif op == "truncate":
            del data[i:]
        elif op == "duplicate":
            j = draw(st.integers(i, min(len(data), i + 200)))
            data[j:j] = data[i:j]
    return bytes(data)


def _file(data: bytes, suffix: str) -> Path:
    path = _TMP / f"input{suffix}"
    path.write_bytes(data)
    return path


def _only_input_errors(read, path):
    try:
        read(path)
    except SymcalError as exc:
        msg = str(exc)
        assert msg and "np." not in msg and "\n" not in msg.strip()
        assert str(path) in msg or path.name in msg, msg


def _inputs(valid: bytes):
    return st.one_of(st.binary(max_size=400), mutated(valid))


# -- the valid files ------------------------------------------------------------------
@pytest.fixture(scope="module")
def valid(model, noisy_campaign):
    from symcal.measurements.campaign_csv import campaign_to_csv
    from symcal.fit.identify import identify
    from symcal.sim.truth import truth_to_json
    from symcal.vision.camera import Camera, camera_to_file

    c, truth = noisy_campaign
    small = c.subset(list(range(0, 12)) + list(range(c.n_rows - 4, c.n_rows)))
    campaign_to_csv(small, _TMP / "v.csv")
    identify(model, c).to_json(_TMP / "v_result.json")
    truth_to_json(truth, _TMP / "v_truth.json")
    camera_to_file(Camera.ideal(), str(_TMP / "v_cam.yaml"))
    camera_to_file(Camera.ideal(), str(_TMP / "v_cam.json"))
    (_TMP / "v_bounds.toml").write_text("[bounds]\nlength = 3.0\nangle = 1.0\n"
                                        "[bounds.parameter]\na2 = [-1.0, 2.0]\n")
    lines = (_TMP / "v.csv").read_text().splitlines()
    poses = ["image," + lines[0].replace(",x,y,z", "")]
    for k, line in enumerate(lines[1:6]):
        f = line.split(",")
        poses.append(",".join([f"img{k}.png"] + f[:8] + [f[-1]]))
    (_TMP / "v_poses.csv").write_text("\n".join(poses) + "\n")
    from symcal.kinematics.model import builtin_model_path
    return {name: (_TMP / f).read_bytes() for name, f in
            [("csv", "v.csv"), ("result", "v_result.json"), ("truth", "v_truth.json"),
             ("yaml", "v_cam.yaml"), ("json", "v_cam.json"), ("bounds", "v_bounds.toml"),
             ("poses", "v_poses.csv")]} | {"model": builtin_model_path("tx60").read_bytes()}


def _fuzz(valid_bytes, suffix, read):
    @settings(suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
              deadline=None)
    @given(_inputs(valid_bytes))
    def run(data):
        _only_input_errors(read, _file(data, suffix))
    run()


def test_valid_files_read(valid, model):
    from symcal.measurements.campaign_csv import campaign_from_csv
    from symcal.kinematics.bounds_toml import bounds_from_toml
    from symcal.kinematics.model_toml import model_from_toml
    from symcal.fit.result import result_from_json
    from symcal.sim.truth import truth_from_json
    from symcal.vision.camera import camera_from_file
    from symcal.vision.measure import read_poses

    assert campaign_from_csv(_file(valid["csv"], ".csv"), 6).n_rows == 16
    assert model_from_toml(_file(valid["model"], ".toml")).n_joints == 6
    assert bounds_from_toml(_file(valid["bounds"], ".toml"), model).default_bounds == (3.0, 1.0)
    assert result_from_json(_file(valid["result"], ".json")).verdict == "calibrated"
    assert len(truth_from_json(_file(valid["truth"], ".json")).deviations) == 22
    assert camera_from_file(_file(valid["yaml"], ".yaml")).f == 2500.0
    assert camera_from_file(_file(valid["json"], ".json")).f == 2500.0
    assert len(read_poses(_file(valid["poses"], ".csv"))) == 5


def test_fuzz_campaign_csv(valid):
    from symcal.measurements.campaign_csv import campaign_from_csv
    _fuzz(valid["csv"], ".csv", lambda p: campaign_from_csv(p, n_joints=6))


def test_fuzz_model_toml(valid):
    from symcal.kinematics.model_toml import model_from_toml
    _fuzz(valid["model"], ".toml", model_from_toml)


def test_fuzz_bounds_toml(valid, model):
    from symcal.kinematics.bounds_toml import bounds_from_toml
    _fuzz(valid["bounds"], ".toml", lambda p: bounds_from_toml(p, model))


def test_fuzz_result_json(valid):
    from symcal.fit.result import result_from_json
    _fuzz(valid["result"], ".json", result_from_json)


def test_fuzz_truth_json(valid):
    from symcal.sim.truth import truth_from_json
    _fuzz(valid["truth"], ".json", truth_from_json)


def test_fuzz_camera_yaml(valid):
    from symcal.vision.camera import camera_from_file
    _fuzz(valid["yaml"], ".yaml", camera_from_file)


def test_fuzz_camera_json(valid):
    from symcal.vision.camera import camera_from_file
    _fuzz(valid["json"], ".json", camera_from_file)


def test_fuzz_poses_csv(valid):
    from symcal.vision.measure import read_poses
    _fuzz(valid["poses"], ".csv", read_poses)


# -- the readers of real-robot data ------------------------------------------------------
_MUKCA = Path(__file__).resolve().parents[2] / "shared" / "data" / "mukca"
needs_data = pytest.mark.skipif(not _MUKCA.is_dir(), reason="../shared/data/mukca not present")


@needs_data
def test_fuzz_urdf():
    from symcal.robots.urdf import model_from_urdf
    valid = (_MUKCA / "urdf" / "panda.urdf").read_bytes()
    _fuzz(valid, ".urdf", lambda p: model_from_urdf(p, "ball_link"))


@needs_data
def test_fuzz_mukca_hole_file():
    import shutil

    from symcal.measurements.importers.mukca import campaign_from_mukca
    folder = _TMP / "mukca_robot"
    if not folder.exists():
        shutil.copytree(_MUKCA / "data" / "panda_7", folder)
    valid = (folder / "front" / "hole_0.csv").read_bytes()

    @settings(suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
              deadline=None)
    @given(_inputs(valid))
    def run(data):
        (folder / "front" / "hole_0.csv").write_bytes(data)
        try:
            campaign_from_mukca(folder)
        except SymcalError as exc:
            assert "np." not in str(exc) and "\n" not in str(exc).strip()
    try:
        run()
    finally:
        (folder / "front" / "hole_0.csv").write_bytes(valid)


def test_fuzz_contact_campaign():
    from symcal.measurements.campaign_csv import campaign_from_csv
    valid = (b"# a contact campaign\nkind,group,q1,q2,q3,x,y,z,length\n"
             b"contact,P/0,1,2,3,0,0,0,\ncontact,P/0,4,5,6,0,0,0,\n"
             b"contact,P/1,1,2,3,0,0,0,\ncontact,P/1,7,8,9,0,0,0,\n"
             b"spacing,P/0~P/1,,,,,,,50\n")
    assert campaign_from_csv(_file(valid, ".csv"), 3).n_rows == 5
    _fuzz(valid, ".csv", lambda p: campaign_from_csv(p, n_joints=3))


def test_poses_header_message_names_the_files_header(tmp_path):
    """A poses file with another file's header: the message shows the header it found (not a
    joint count invented from its columns), and names a campaign CSV as one."""
    from symcal.errors import CampaignError
    from symcal.vision.measure import read_poses

    p = tmp_path / "targets.csv"
    p.write_text("x,y,z,rx,ry,rz\n1,2,3,0,0,0\n")
    with pytest.raises(CampaignError) as e:
        read_poses(p)
    msg = str(e.value)
    assert "q1,...,qN" in msg and "'x,y,z,rx,ry,rz'" in msg and "q2" not in msg
    p.write_text("kind,group,q1,q2,q3,q4,q5,q6,x,y,z,length\npoint,S1,0,0,0,0,0,0,0,0,0,\n")
    with pytest.raises(CampaignError, match="a campaign CSV, for symcal solve --data"):
        read_poses(p)
