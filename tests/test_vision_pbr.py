"""The detector on physically based images (Mitsuba 3, ``tests/data/pbr``) that it was not
built on: the set's own geometry checked on self-luminous spheres, every sphere found, and
no ``ok`` that is wrong by more than 3 predicted std or 50 µm."""

import sys
from pathlib import Path

import numpy as np
import pytest

from symcal.vision.detect import measure_sphere

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "studies"))
from vision_pbr import load_set  # noqa: E402

#: statuses that say the sphere is not whole, or is two, or the wrong size: every sphere of
#: the set is one, whole, at 150-200 mm. ("no sphere" is a fair answer where a side light
#: leaves half the sphere as dark as the table.)
FOUND_WRONG = ("cut by border", "two spheres", "wrong apparent size")


@pytest.fixture(scope="module")
def measured():
    cam, D, items = load_set()
    return [(name, light, measure_sphere(img, cam, D), centre) for name, light, img, centre in items]


def _errors_um(m, centre):
    e = (m.xyz - centre) * 1000
    return float(np.hypot(e[0], e[1])), float(abs(e[2]))


def test_the_set_has_every_lighting(measured):
    lights = {light for _, light, _, _ in measured}
    assert len(measured) >= 56 and len(lights) == 8


def test_the_sets_geometry_on_self_luminous_spheres(measured):
    """A self-luminous sphere is a flat disc: measured to the micrometre, which checks the
    renderer's camera, the distortion resampling and the stored centres. Its ground is black,
    its noise cut off at 0: without the cut-off's correction (``edges._censored_level``) every
    depth came out long, by +3.8 µm on average, and the worst lateral error was 3.5 of its
    std."""
    check = [(m, c) for _, light, m, c in measured if light.startswith("uniform")]
    assert len(check) >= 7
    depth = []
    for m, c in check:
        assert m.ok, m.status
        lat, _ = _errors_um(m, c)
        assert lat <= 5.0 and lat <= 3 * np.hypot(*m.std_xyz[:2]) * 1000, (lat, m.std_xyz)
        depth.append((m.xyz[2] - c[2]) * 1000)
    assert max(np.abs(depth)) <= 15.0, depth
    assert abs(np.mean(depth)) <= 1.5, depth  # 7 images, each depth std 1.3-2.7 µm


def test_no_status_misreads_the_scene(measured):
    """Path-traced and sensor noise fray a thresholded outline, and the background round a
    half-lit sphere touches every border; neither is read as a sphere cut by the border."""
    wrong = [(name, m.status) for name, _, m, _ in measured if m.status in FOUND_WRONG]
    assert not wrong, wrong


def test_never_confidently_wrong(measured):
    """Every image measured ``ok``, the self-luminous checks included, is within 3 predicted
    std and 50 µm laterally, and within 3 predicted std in depth (the limb model's own error
    is in its std)."""
    for name, light, m, c in measured:
        if m.ok:
            lat, _ = _errors_um(m, c)
            s_lat = float(np.hypot(*m.std_xyz[:2])) * 1000
            assert lat <= 50.0 and lat <= 3 * s_lat, (name, light, lat, s_lat)
            _, dz = _errors_um(m, c)
            assert dz <= 3 * m.std_xyz[2] * 1000, (name, light, dz, m.std_xyz[2])


def test_the_exact_silhouette_is_where_a_flat_disc_has_its_rim():
    """The study's exact silhouette (the tangent cone of the stored centre through the
    camera's distortion, by bisection) against the rim of the self-luminous checks, a flat
    disc, placed by the limb model at the blur the flat-disc model measures on them: within
    0.03 px on every check (0.03 px is a 0.04 mm error in depth at 170 mm)."""
    from vision_pbr import rim_offset

    cam, D, items = load_set()
    for name, light, img, centre in items:
        if light.startswith("uniform"):
            blur = measure_sphere(img, cam, D).blur_px
            offset, step, _ = rim_offset(cam, D, img, centre, (blur,))
            assert abs(offset) <= 0.03 and step > 150, (name, offset, step)
