"""The vision gate: predicted std of the centre, blur, rim fraction, per-row sigmas."""

import numpy as np
import pytest
from scipy.special import ndtr

from symcal.vision.camera import Camera
from symcal.vision.detect import DetectSettings, measure_sphere
from symcal.vision.quality import effective_points, step_blur
from symcal.vision.render import render_sphere

K = np.array([[1600.0, 0, 641.3], [0, 1602.0, 478.6], [0, 0, 1]])
CAM = Camera(K, np.array([-0.08, 0.05, 0.0006, -0.0004, 0.0]), 1280, 960)
D = 12.7
C = np.array([4.0, -2.0, 160.0])


def test_effective_points_of_white_and_moving_average_noise():
    rng = np.random.default_rng(0)
    white = rng.normal(size=4000)
    assert effective_points(white) == pytest.approx(4000, rel=0.1)
    # A moving average of 4 white values: rho = 3/4, 1/2, 1/4, so n_eff = n / 4.
    ma = np.convolve(np.r_[white, white[:3]], np.ones(4) / 4, mode="valid")[:4000]
    assert effective_points(ma) == pytest.approx(1000, rel=0.2)


@pytest.mark.parametrize("s", [0.5, 1.0, 2.5])
def test_step_blur_of_a_gaussian_step(s):
    t = np.linspace(-10 * s, 10 * s, 2001)
    level = ndtr(-(t - 0.3) / s)
    assert step_blur(level[None], t)[0] == pytest.approx(s, rel=1e-3)


def test_step_blur_of_noisy_steps_does_not_grow_with_the_profile():
    """With the samples' noise variance added back, the blur of a noisy Gaussian step is the
    step's own (2%) on a short and on a four times longer profile; left out, the estimate
    drifts with the profile's length."""
    rng = np.random.default_rng(0)
    s, noise = 2.0, 0.05
    est, raw = [], []
    for half in (10.0, 40.0):
        t = np.arange(-half, half + 0.25, 0.5)
        level = ndtr(-(t[None, :] - 0.2) / s) + rng.normal(0, noise, (4000, len(t)))
        est.append(np.median(step_blur(level, t, noise ** 2)))
        raw.append(np.median(step_blur(level, t)))
    np.testing.assert_allclose(est, s, rtol=0.02)
    assert abs(raw[1] - raw[0]) > 0.1 * s


def test_predicted_std_matches_the_spread_of_200_renders():
    """Over 200 noisy renders of one scene the centre's spread is the predicted std (25%)."""
    rng = np.random.default_rng(7)
    xyz, std = [], []
    for _ in range(200):
        m = measure_sphere(render_sphere(CAM, C, D, noise_sigma=6.0, rng=rng), CAM, D)
        assert m.ok, m.status
        xyz.append(m.xyz)
        std.append(m.std_xyz)
    spread = np.std(np.array(xyz), axis=0, ddof=1)
    predicted = np.median(np.array(std), axis=0)
    np.testing.assert_allclose(spread / predicted, 1.0, atol=0.25)
    # and the mean is the truth within its own standard error (no bias from the edge model)
    assert np.all(np.abs(np.mean(xyz, axis=0) - C) < 4 * spread / np.sqrt(200) + 1e-4)


@pytest.mark.parametrize("blur", [1.0, 2.0])
def test_blur_does_not_move_the_depth(blur):
    """A blurred disc's step lies inside its rim by s^2/(2r); the edge model corrects it."""
    rng = np.random.default_rng(1)
    dz = []
    for _ in range(4):
        m = measure_sphere(render_sphere(CAM, C, D, noise_sigma=2.0, blur_sigma=blur, rng=rng),
                           CAM, D)
        assert m.ok and m.blur_px == pytest.approx(np.hypot(blur, 0.5), abs=0.35)
        dz.append(m.xyz[2] - C[2])
    assert abs(np.mean(dz)) < 0.02  # was 0.033 mm (1 px) and 0.091 mm (2 px) uncorrected


def test_heavy_blur_is_measured_on_longer_profiles():
    """A 5 px blur on a 64 px disc does not fit in the default profiles (+-8 px): they are
    taken again, long enough to hold it, and the centre is right within its own std."""
    for seed in range(3):
        m = measure_sphere(render_sphere(CAM, C, D, noise_sigma=2.0, blur_sigma=5.0,
                                         rng=np.random.default_rng(seed)), CAM, D)
        assert m.ok and m.blur_px == pytest.approx(np.hypot(5.0, 0.5), abs=0.35), m.status
        e = m.xyz - C
        assert np.hypot(e[0], e[1]) <= 3 * np.hypot(*m.std_xyz[:2]) and abs(e[2]) <= 0.05
        assert abs(e[2]) <= 3 * m.std_xyz[2], (e, m.std_xyz)


def test_blur_beyond_half_the_radius_is_blurred_not_ok():
    """A 12 px blur on a 64 px disc: profiles long enough to hold it would reach past half
    the radius, so the edge model does not hold and the status says so."""
    m = measure_sphere(render_sphere(CAM, C, D, noise_sigma=2.0, blur_sigma=12.0,
                                     rng=np.random.default_rng(2)), CAM, D)
    assert m.status == "blurred" and np.all(np.isnan(m.xyz))


def test_uncertain_above_max_std():
    img = render_sphere(CAM, C, D, noise_sigma=16.0, rng=np.random.default_rng(3))
    m = measure_sphere(img, CAM, D)
    assert m.ok and 0.001 < m.std_xyz[0] < 0.015
    strict = measure_sphere(img, CAM, D, DetectSettings(max_std_mm=0.001))
    assert strict.status == "uncertain" and np.all(np.isnan(strict.xyz))
    np.testing.assert_allclose(strict.std_xyz, m.std_xyz)  # it still says how uncertain


def test_partial_rim():
    img = render_sphere(CAM, C, D, noise_sigma=2.0, rng=np.random.default_rng(4))
    u = K[0, 2] + K[0, 0] * C[0] / C[2] + K[0, 0] * D / 2 / C[2]
    img[:, int(u - 5):] = 30  # a chord of the disc hidden at the table's grey
    m = measure_sphere(img, CAM, D)
    assert 0.75 < m.rim_fraction < 0.9
    assert measure_sphere(img, CAM, D, DetectSettings(min_rim_fraction=0.9)).status == "partial rim"


def test_a_ground_cut_off_at_black_has_its_level_fitted_not_its_median():
    """Sensor noise on a black ground, cut at 0 and rounded: the Tobit fit finds the level
    (0) and the noise (2 grey levels), where the median says 0.7; and the cut-off pixel's mean
    agrees with a Monte-Carlo average of the same process at every level."""
    from symcal.vision.edges import _censored_level, _censored_mean

    rng = np.random.default_rng(3)
    I = np.clip(np.rint(rng.normal(0.0, 2.0, (200, 200))), 0, 255)
    ring = (50.0, 90.0)
    level, sd, end, sign = _censored_level(I, 100.0, 100.0, *ring, np.iinfo(np.uint8))
    yy, xx = np.mgrid[0:200, 0:200]
    d = np.hypot(xx - 100.0, yy - 100.0)
    sel = (d >= ring[0]) & (d <= ring[1])
    assert np.median(_bilinear_like(I)[sel]) > 0.5  # what the median of samples would say
    assert abs(level) < 0.1 and abs(sd - 2.0) < 0.1 and (end, sign) == (0, 1.0)
    for mu in (-1.0, 0.0, 1.5, 4.0, 10.0):
        mc = np.mean(np.clip(np.rint(mu + rng.normal(0, 2.0, 400000)), 0, 255))
        assert abs(float(_censored_mean(mu, 2.0, 0, 1.0)) - mc) < 0.01, mu
    # an uncut ground leaves the median in charge
    J = np.rint(30.0 + rng.normal(0.0, 2.0, (200, 200)))
    assert _censored_level(J, 100.0, 100.0, *ring, np.iinfo(np.uint8)) is None


def _bilinear_like(I):
    """The mean of each pixel's 2 x 2 neighbourhood: what bilinear samples average."""
    return 0.25 * (I + np.roll(I, 1, 0) + np.roll(I, 1, 1) + np.roll(np.roll(I, 1, 0), 1, 1))
