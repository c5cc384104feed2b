"""Hand-eye: the camera's mount on the flange from board views, against a simulated truth."""

import math

import numpy as np
import pytest

from symcal.kinematics.frames import tool_from_frame
from symcal.kinematics.model_toml import load_model
from symcal.kinematics.reference import link_transforms
from symcal.sim.cell import board_views, look_at_poses, simulated_cell
from symcal.sim.examples import _camera
from symcal.vision.boards import board_from_spec
from symcal.vision.handeye import _difference, hand_eye, _rvec


@pytest.fixture(scope="module")
def cell():
    model = load_model("tx60")
    return simulated_cell(model, _camera(), board_from_spec("chessboard:9x6:25"), {}, seed=3)


def _board_centre(cell):
    return cell.board_pose[:3, :3] @ np.array([100.0, 62.5, 0]) + cell.board_pose[:3, 3]


@pytest.mark.parametrize("seed", [0, 1])
def test_mount_within_tolerance_and_three_std(cell, seed):
    rng = np.random.default_rng(seed)
    q = look_at_poses(cell.model, _board_centre(cell), (450, 600), rng, 20)
    views = board_views(cell, q, 0.2, rng)
    assert len(views) == 20
    r = hand_eye(views, cell.camera, cell.model)
    assert r.verdict == "ok", r.reason
    ang, dist = _difference(r.X, cell.mount)
    assert dist < 0.2 and ang < 0.05
    # per component, in the flange frame, against the reported std
    dt = r.X[:3, 3] - cell.mount[:3, 3]
    dr = np.degrees(_rvec(r.X[:3, :3] @ cell.mount[:3, :3].T))
    z = np.r_[dt / [r.std[k] for k in "xyz"], dr / [r.std[k] for k in ("rx", "ry", "rz")]]
    assert np.all(np.abs(z) < 3), z
    # the corner noise is recovered from the residuals
    assert abs(r.sigma_px - 0.2) < 0.02
    # the refinement is at least as good as every OpenCV start
    assert all(r.rms_px <= m["rms_px"] + 1e-9 for m in r.methods.values())
    assert {"tsai", "park", "horaud", "andreff", "daniilidis"} <= set(r.methods)


def test_views_about_one_axis_get_the_verdict(cell):
    # only the last joint turns: every relative rotation is about the flange axis
    rng = np.random.default_rng(0)
    q0 = look_at_poses(cell.model, _board_centre(cell), 500.0, rng, 1, max_tilt=10, min_tilt=10)[0]
    q = np.repeat(q0[None], 12, 0)
    q[:, 5] += np.linspace(-60, 60, 12)
    views = board_views(cell, q, 0.2, rng)
    r = hand_eye(views, cell.camera, cell.model)
    assert r.verdict == "poor views"
    assert "second" in r.reason and "axis" in r.reason


def test_nearly_parallel_views_get_the_verdict(cell):
    rng = np.random.default_rng(1)
    c = _board_centre(cell)
    pts = c + np.column_stack([rng.uniform(-40, 40, 10), rng.uniform(-40, 40, 10), np.zeros(10)])
    q = np.array([look_at_poses(cell.model, p, 450.0, rng, 1, max_tilt=10.0, min_tilt=10.0,
                                max_roll=0.0, azimuth=0.0)[0] for p in pts])
    r = hand_eye(board_views(cell, q, 0.2, rng), cell.camera, cell.model)
    assert r.verdict == "poor views"
    assert "parallel" in r.reason


def test_tool_row_of_a_frame_round_trips():
    rng = np.random.default_rng(5)
    for _ in range(20):
        row = np.r_[rng.uniform(-180, 180), rng.uniform(-50, 50), rng.uniform(-90, 90),
                    rng.uniform(-20, 20), rng.uniform(-20, 20)]
        T = link_transforms(np.zeros(1), math.radians(row[0]), row[1], row[2],
                            math.radians(row[3]), math.radians(row[4]))[0]
        got, along = tool_from_frame(T)
        assert np.allclose(got, row, atol=1e-9) and abs(along) < 1e-9
        # the optical centre moved along the axis: the same row, `along` says by how much
        T2 = T.copy()
        T2[:3, 3] += 7.5 * T[:3, 2]
        got, along = tool_from_frame(T2)
        assert np.allclose(got, row, atol=1e-9) and abs(along - 7.5) < 1e-9


def test_any_mount_is_held_exactly_by_the_model():
    # random mounts (any roll against the offset's direction): the last link's a and the
    # tool row reproduce the camera frame, its origin at the optical centre
    import cv2

    from symcal.kinematics.chain import Chain
    from symcal.kinematics.frames import mount_in_model

    model = load_model("tx60")
    rng = np.random.default_rng(2)
    F = Chain(model).flange_pose([[0, 0, 0, 0, 0, 0]])[0]
    for _ in range(20):
        X = np.eye(4)
        X[:3, :3] = cv2.Rodrigues(rng.normal(size=3) * np.r_[0.1, 0.1, 2.0])[0]
        X[:3, 3] = rng.uniform(-80, 80, 3)
        values, along = mount_in_model(model, X)
        m = model.with_deviations({k: v - model.value(k) for k, v in values.items()})
        T = Chain(m).tool_pose([[0, 0, 0, 0, 0, 0]])[0]
        T[:3, 3] += along * T[:3, 2]
        assert np.allclose(T, F @ X, atol=1e-9)
        theta = np.radians(values["theta7"])
        if abs(np.sin(theta)) > 0.2:  # a shift along the last link's x holds it
            assert abs(along) < 1e-9


def _mount_z(r, cell, cov):
    """Mount error over the std of covariance `cov` (6 x 6: rotation [rad], translation [mm])."""
    dt = r.X[:3, 3] - cell.mount[:3, 3]
    dr = _rvec(r.X[:3, :3] @ cell.mount[:3, :3].T)
    return np.r_[dr, dt] / np.sqrt(np.diag(cov[:6, :6]))


def test_a_focal_error_is_found_by_the_arm_s_motion(cell):
    # the camera file's fx, fy are 0.3 % short (a hand-held calibration's error): held, the
    # mount is D df/f (~1.5 mm) off along the optical axis, far outside its std; refined
    # under the file's std, the focal lengths and the mount come back within 3 std
    from symcal.vision.camera import Camera

    rng = np.random.default_rng(4)
    q = look_at_poses(cell.model, _board_centre(cell), (450, 600), rng, 20)
    views = board_views(cell, q, 0.2, rng)
    K = cell.camera.K.copy()
    K[0, 0] *= 0.997
    K[1, 1] *= 0.997
    wrong = Camera(K, cell.camera.dist, cell.camera.width, cell.camera.height)
    held = hand_eye(views, wrong, cell.model)
    assert _difference(held.X, cell.mount)[1] > 1.0
    assert np.max(np.abs(_mount_z(held, cell, held.cov))) > 10
    r = hand_eye(views, wrong, cell.model, focal_std=(5.0, 5.0))
    assert np.all(np.abs(_mount_z(r, cell, r.cov)) < 3)
    assert _difference(r.X, cell.mount)[1] < 0.2
    for i, k in ((0, "fx"), (1, "fy")):
        assert abs(r.camera.K[i, i] - cell.camera.K[i, i]) < 3 * r.std[k]
        assert r.std[k] < 1.0  # the views fix it better than the file's 5 px


def test_the_arm_s_uncertainty_reaches_the_mount_s_std():
    # the true arm is off the one the hand-eye uses by errors drawn from a covariance: the
    # views' std alone is far too small; with the covariance propagated it holds the error
    model = load_model("tx60")
    names = ["a2", "d4", "theta5", "alpha4", "d5"]
    sd = np.array([0.2, 0.2, 0.03, 0.03, 0.2])
    dev = dict(zip(names, np.random.default_rng(7).normal(0, sd)))
    cell = simulated_cell(model, _camera(), board_from_spec("chessboard:9x6:25"), {},
                          deviations=dev, seed=3)
    rng = np.random.default_rng(2)
    views = board_views(cell, look_at_poses(model, _board_centre(cell), (450, 600), rng, 20),
                        0.2, rng)
    cov = {"names": names, "matrix": np.diag(sd ** 2).tolist()}
    r = hand_eye(views, cell.camera, model, model.nominal_vector(), arm_cov=cov)
    z_views = _mount_z(r, cell, r.extra["cov_views"])
    z = _mount_z(r, cell, r.cov)
    assert np.max(np.abs(z_views)) > 5, z_views
    assert np.all(np.abs(z) < 3), z
    assert r.std["x"] > 3 * r.extra["std_views"]["x"]


@pytest.mark.parametrize("extra, word", [(["--camera-out", "c2.yaml"], "--focal-std"),
                                         (["--focal-std", "-1"], "positive"),
                                         (["--focal-std", "1", "1", "1"], "one or two")])
def test_focal_options_are_checked(tmp_path, capsys, monkeypatch, extra, word):
    from symcal.cli.main import main

    monkeypatch.chdir(tmp_path)
    for f in ("cam.yaml", "j.csv", "a.png"):
        (tmp_path / f).write_text("x")
    rc = main(["camera", "handeye", "--model", "tx60", "--camera", "cam.yaml", "--board",
               "chessboard:9x6:25", "--joints", "j.csv", "a.png", "--out", "he.json", *extra])
    err = capsys.readouterr().err
    assert rc == 2 and word in err and "Traceback" not in err
    assert not (tmp_path / "he.json").exists()


def test_a_chessboard_found_from_its_other_end_is_turned_back(cell):
    # a board turned by more than 90 deg in the image has its corners found from the other
    # end (the pattern is symmetric under a half turn): such views are reversed back
    from symcal.vision.handeye import BoardView

    rng = np.random.default_rng(0)
    q = look_at_poses(cell.model, _board_centre(cell), (450, 600), rng, 20)
    views = board_views(cell, q, 0.2, rng)
    good = hand_eye(views, cell.camera, cell.model)
    bad = [BoardView(v.name, v.q, v.object_points, v.image_points[::-1].copy())
           if k in (3, 11) else v for k, v in enumerate(views)]
    r = hand_eye(bad, cell.camera, cell.model)
    assert sorted(r.extra["reversed_views"]) == sorted([views[3].name, views[11].name])
    assert good.extra["reversed_views"] == []
    assert _difference(r.X, good.X)[1] < 1e-6 and r.verdict == "ok"
