"""symcal camera calibrate recovers a synthetic camera from rendered chessboard views."""

import numpy as np
import pytest

from symcal.cli.main import main
from symcal.errors import InputError
from symcal.vision.boards import Board, board_from_spec, render_board
from symcal.vision.camera import Camera, camera_from_file

TRUE = Camera(np.array([[900.0, 0, 402.7], [0, 903.0, 296.4], [0, 0, 1]]),
              np.array([-0.11, 0.06, 0.0008, -0.0004, 0.0]), 800, 600)
BOARD = Board(9, 6, 20.0)


@pytest.fixture(scope="module")
def views(tmp_path_factory):
    import cv2
    d = tmp_path_factory.mktemp("board")
    rng = np.random.default_rng(0)
    paths = []
    for k in range(20):  # varied tilts (15-45 deg) filling most of the frame
        axis = rng.normal(size=3)
        axis[2] *= 0.3
        rv = axis / np.linalg.norm(axis) * np.radians(rng.uniform(15, 45))
        R, _ = cv2.Rodrigues(rv)
        centre = np.array([4 * 20.0, 2.5 * 20.0, 0.0])
        tv = np.array([rng.uniform(-30, 30), rng.uniform(-25, 25), rng.uniform(300, 380)]) - R @ centre
        img = render_board(TRUE, BOARD, rv, tv, supersample=2, noise=1.0, rng=rng)
        p = d / f"view{k:02d}.png"
        cv2.imwrite(str(p), img)
        paths.append(str(p))
    return paths


def test_recovers_intrinsics(views, tmp_path, capsys):
    out = tmp_path / "cam.yaml"
    assert main(["camera", "calibrate", "--board", "chessboard:9x6:20", *views,
                 "--out", str(out)]) == 0
    assert "reprojection RMS" in capsys.readouterr().out
    cam = camera_from_file(out)
    assert (cam.width, cam.height) == (800, 600)
    assert abs(cam.K[0, 0] / TRUE.K[0, 0] - 1) <= 1e-3
    assert abs(cam.K[1, 1] / TRUE.K[1, 1] - 1) <= 1e-3
    assert abs(cam.K[0, 2] - TRUE.K[0, 2]) <= 0.5 and abs(cam.K[1, 2] - TRUE.K[1, 2]) <= 0.5
    assert np.allclose(cam.dist[:2], TRUE.dist[:2], atol=0.01)


def test_missing_board_and_bad_specs(views, tmp_path, capsys):
    import cv2
    blank = tmp_path / "blank.png"
    cv2.imwrite(str(blank), np.full((600, 800), 128, np.uint8))
    out = tmp_path / "cam.json"
    assert main(["camera", "calibrate", "--board", "chessboard:9x6:20", *views[:5], str(blank),
                 "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert "blank.png: no 9x6 chessboard found" in err and out.exists()
    assert camera_from_file(out).width == 800
    for spec in ("chessboard:9x6", "chessboard:6x6:20", "chessboard:9x6:-1", "charuco:9x6:20"):
        with pytest.raises(InputError, match="--board"):
            board_from_spec(spec)
    good = tmp_path / "keep.yaml"
    good.write_text("keep")
    import shutil

    blank2 = shutil.copy(blank, tmp_path / "blank2.png")  # two blank views (one twice: refused)
    assert main(["camera", "calibrate", "--board", "chessboard:9x6:20", str(blank), str(blank2),
                 "--out", str(good)]) == 2
    assert "found in 0 of 2 images" in capsys.readouterr().err
    assert good.read_text() == "keep"


CHARUCO = "charuco:10x7:30:22:5X5_100"


def _charuco_views(camera, board, n, rng, distance=(480, 600)):
    """`n` views at 15-40 deg tilts, some cut by the frame (a ChArUco board may be)."""
    import cv2
    views = []
    for k in range(n):
        axis = rng.normal(size=3)
        axis[2] *= 0.3
        rv = axis / np.linalg.norm(axis) * np.radians(rng.uniform(15, 40))
        R, _ = cv2.Rodrigues(rv)
        centre = np.array([5 * 30.0, 3.5 * 30.0, 0.0])
        tv = np.array([rng.uniform(-90, 90), rng.uniform(-70, 70), rng.uniform(*distance)]) \
            - R @ centre
        views.append((f"view{k:02d}", render_board(camera, board, rv, tv, supersample=2,
                                                   noise=1.0, rng=rng)))
    return views


def test_charuco_specs():
    b = board_from_spec(CHARUCO)
    assert (b.cols, b.rows, b.square, b.marker, b.dictionary, b.legacy) == \
        (10, 7, 30.0, 22.0, "5X5_100", False)
    assert board_from_spec("charuco:7x5:20:15").dictionary == "6X6_250"
    assert board_from_spec("charuco:8x6:20:15:DICT_4X4_50:legacy").legacy
    # every inner corner, at the square pitch, ids row-major
    obj = b.object_points()
    assert obj.shape == (9 * 6, 3) and np.allclose(obj[1] - obj[0], [30, 0, 0])
    for spec, msg in (("charuco:7x5:20", "MARKER_MM"), ("charuco:7x5:20:25", "smaller than"),
                      ("charuco:7x5:20:15:9X9_1", "unknown ArUco dictionary"),
                      ("charuco:30x30:20:15:4X4_50", "has only 50"),
                      ("charuco:2x5:20:15", "3x3"), ("charuco:7x5:20:x", "must be a number")):
        with pytest.raises(InputError, match=msg):
            board_from_spec(spec)


def test_charuco_partial_views_recover_the_camera():
    """Views cut by the frame still count: each marker names its corners."""
    from symcal.vision.calibrate import calibrate_camera
    board = board_from_spec(CHARUCO)
    views = _charuco_views(TRUE, board, 14, np.random.default_rng(3), distance=(330, 420))
    found = [board.find(img) for _, img in views]
    counts = [0 if isinstance(f, str) else len(f[0]) for f in found]
    assert min(counts) >= 6 and min(counts) < len(board.object_points())  # some are partial
    r = calibrate_camera(views, board, progress=False)
    assert not r.failed and r.rms_px < 0.3
    K = r.camera.K
    assert abs(K[0, 0] / TRUE.K[0, 0] - 1) <= 1e-3 and abs(K[1, 1] / TRUE.K[1, 1] - 1) <= 1e-3
    # every intrinsic within 3 of OpenCV's own standard deviations
    for name, est, true in (("fx", K[0, 0], TRUE.K[0, 0]), ("fy", K[1, 1], TRUE.K[1, 1]),
                            ("cx", K[0, 2], TRUE.K[0, 2]), ("cy", K[1, 2], TRUE.K[1, 2]),
                            ("k1", r.camera.dist[0], TRUE.dist[0]),
                            ("k2", r.camera.dist[1], TRUE.dist[1])):
        assert abs(est - true) <= 3 * r.std[name], (name, est, true, r.std[name])


def test_charuco_wrong_dictionary_says_so(tmp_path, capsys):
    import cv2
    board = board_from_spec(CHARUCO)
    views = _charuco_views(TRUE, board, 3, np.random.default_rng(4), distance=(330, 420))
    paths = []
    for name, img in views:
        paths.append(str(tmp_path / f"{name}.png"))
        cv2.imwrite(paths[-1], img)
    out = tmp_path / "cam.yaml"
    assert main(["camera", "calibrate", "--board", "charuco:10x7:30:22:4X4_50", *paths,
                 "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "no marker of the 10x7 ChArUco board (4X4_50) found (check the dictionary)" in err
    assert not out.exists()


def test_closed_loop_charuco_camera_measure_solve():
    """Rendered ChArUco views -> camera calibrate -> rendered sphere campaign (the true
    camera) -> measure (the calibrated camera) -> solve: calibrated, every parameter within
    4 std of the truth."""
    from symcal.fit.identify import Identification, SolveOptions
    from symcal.kinematics.model_toml import load_model
    from symcal.sim.simulate import SimulationSettings, simulate_campaign
    from symcal.vision.calibrate import calibrate_camera
    from symcal.vision.detect import measure_sphere
    from symcal.vision.measure import campaign_from_measurements
    from symcal.vision.render import render_sphere

    true_cam = Camera(np.array([[1600.0, 0, 641.3], [0, 1602.0, 478.6], [0, 0, 1]]),
                      np.array([-0.08, 0.05, 0.0006, -0.0004, 0.0]), 1280, 960)
    board = board_from_spec(CHARUCO)
    rng = np.random.default_rng(5)
    cal = calibrate_camera(_charuco_views(true_cam, board, 12, rng), board, progress=False)
    assert not cal.failed
    model = load_model("tx60")
    campaign, truth = simulate_campaign(model, None, SimulationSettings(
        seed=2, poses_per_sphere=20, n_pairs=8))
    results = [(f"{i}.png", measure_sphere(render_sphere(true_cam, campaign.xyz[i], 25.4,
                                                         noise_sigma=2.0, rng=rng),
                                           cal.camera, 25.4)) for i in range(campaign.n_rows)]
    assert all(m.ok for _, m in results)
    poses = {f"{i}.png": (campaign.kind[i], campaign.group[i], campaign.q[i].tolist(),
                          float(campaign.length[i]), int(campaign.line[i]))
             for i in range(campaign.n_rows)}
    measured, _, dropped = campaign_from_measurements(results, poses)
    assert measured.n_rows == campaign.n_rows and not dropped
    r = Identification(model, measured).solve(SolveOptions(sigma_point=0.02))
    assert r.verdict == "calibrated"
    z = {n: (p["deviation"] - truth.deviations[n]) / p["std"] for n, p in r.parameters.items()}
    assert max(abs(v) for v in z.values()) < 4.0, z
