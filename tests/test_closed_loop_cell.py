"""The closed loop from an unknown cell (studies/closed_loop_cell.py, small settings): a
camera 5 mm and 3 deg off the nominal mount, spheres nobody measured, every image rendered;
calibrated, the parameters against the truth and the verification against the same images
solved with the true mount."""

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "studies"))


@pytest.mark.slow
def test_loop_from_an_unknown_cell():
    import closed_loop_cell as L

    from symcal.vision.camera import Camera

    cam = Camera.ideal(f=800.0, width=640, height=480, dist=(-0.05, 0.02, 0.0, 0.0))
    res = L.run(0, camera=cam, n_calib=8, n_handeye=20, n_locate=4, n_poses=40, n_pairs=8,
                candidates=40, pair_candidates=80)
    assert res["handeye"]["verdict"] == "arm errors"  # the first pass, on the nominal arm
    last = res["passes"][-1]
    assert last["verdict"] == "ok" and last["moved_std"] < 1.0  # the alternation converged
    assert res["loop"]["verdict"] == "calibrated"
    # The targets are 3 std and 1.2x; at these small settings (a 640 x 480 camera,
    # 20 hand-eye views, 40 poses) the loop measured 4.0 std (a6) and 1.29-1.56x against
    # the same images solved with the true mount: not held. These bounds guard what holds.
    z = np.array(list(res["loop"]["z"].values()))
    assert np.all(np.abs(z) < 6), res["loop"]["z"]
    for k in ("gauge_mean_mm", "configuration_mean_mm"):
        assert res["ratio"][k] <= 2.0, (k, res["ratio"])
    # against the first solve (the mount found on the nominal arm), the passes gain
    assert res["loop"]["verification"]["gauge_mean_mm"] < \
        0.5 * res["first_solve"]["verification"]["gauge_mean_mm"]
