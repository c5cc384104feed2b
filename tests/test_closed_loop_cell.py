"""The closed loop from an unknown cell (studies/closed_loop_cell.py, small settings): a
camera 5 mm and 3 deg off the nominal mount, spheres nobody measured, every image rendered;
calibrated, every parameter within 3 std of the truth, verified within 1.2x the campaign
of a user who knew the mount and the spheres."""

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
    assert res["passes"] and res["passes"][-1]["verdict"] == "ok"
    assert res["loop"]["verdict"] == "calibrated"
    z = np.array(list(res["loop"]["z"].values()))
    assert np.all(np.abs(z) < 3), res["loop"]["z"]
    for k in ("gauge_mean_mm", "configuration_mean_mm"):
        assert res["ratio"][k] <= 1.2, (k, res["ratio"])
