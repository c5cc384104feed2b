
import numpy as np
import pytest

cv2 = pytest.importorskip("cv2")

from symcal.cli.main import main
from symcal.errors import InputError
from symcal.vision.camera import Camera, camera_from_file, camera_to_file
from symcal.vision.detect import DetectSettings, measure_sphere
from symcal.vision.conic import centre_from_conic, fit_conic_robust
from symcal.vision.measure import centring_motion
from symcal.vision.render import distort_normalized, render_sphere, undistort_normalized

D = 25.4
DIST = (-0.08, 0.04, 0.0008, -0.0006)


def field_positions(rng, n):
    """Stand-off 150-200 mm, up to 40% of the half-width off axis (f = 2500, 2048 px)."""
    z = rng.uniform(150, 200, n)
    off = rng.uniform(0, 0.4, n) * 1024 / 2500 * z
    ang = rng.uniform(0, 2 * np.pi, n)
    return np.column_stack([off * np.cos(ang), 0.75 * off * np.sin(ang), z])


def test_cone_centre_is_exact():
    """Points on the exact tangent cone of a sphere -> the centre to round-off."""
    c, R = np.array([30.0, -20.0, 170.0]), 12.7
    d = np.linalg.norm(c)
    e = c / d
    u = np.cross(e, [1.0, 0, 0])
    u /= np.linalg.norm(u)
    w = np.cross(e, u)
    alpha = np.arcsin(R / d)
    phi = np.linspace(0, 2 * np.pi, 50, endpoint=False)
    rays = np.cos(alpha) * e[None] + np.sin(alpha) * (np.cos(phi)[:, None] * u + np.sin(phi)[:, None] * w)
    x, y = rays[:, 0] / rays[:, 2], rays[:, 1] / rays[:, 2]
    a, keep = fit_conic_robust(x, y)
    assert keep.all()
    np.testing.assert_allclose(centre_from_conic(a, R), c, atol=1e-9)


def test_renderer_distortion_inverse_matches_opencv():
    rng = np.random.default_rng(0)
    xd, yd = rng.uniform(-0.4, 0.4, 200), rng.uniform(-0.3, 0.3, 200)
    xu, yu = undistort_normalized(xd, yd, DIST)
    rx, ry = distort_normalized(xu, yu, DIST)
    np.testing.assert_allclose(np.column_stack([rx, ry]), np.column_stack([xd, yd]), atol=1e-13)
    K = np.eye(3)
    crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-15)
    ref = cv2.undistortPoints(np.column_stack([xd, yd]).reshape(-1, 1, 2), K, np.array(DIST),
                              criteria=crit).reshape(-1, 2)
    np.testing.assert_allclose(np.column_stack([xu, yu]), ref, atol=1e-9)


def test_renderer_area_on_axis():
    cam = Camera.ideal()
    z = 170.0
    img = render_sphere(cam, [0, 0, z], D, foreground=255, background=0, supersample=8)
    r = cam.f * np.tan(np.arcsin(0.5 * D / z))
    assert img.astype(float).sum() / 255 == pytest.approx(np.pi * r * r, rel=2e-4)


@pytest.mark.parametrize("dist", [(0, 0, 0, 0), DIST], ids=["no distortion", "k1 k2 p1 p2"])
def test_accuracy_across_the_field(dist):
    cam = Camera.ideal(dist=dist)
    rng = np.random.default_rng(5)
    err, naive = [], []
    for k, c in enumerate(field_positions(rng, 10)):
        img = render_sphere(cam, c, D, bright=bool(k % 2), noise_sigma=2.0, rng=rng)
        m = measure_sphere(img, cam, D)
        assert m.ok, m.status
        assert m.n_edge > 500 and m.edge_rms_px < 0.2
        err.append(m.xyz - c)
        naive.append(m.naive_xyz - c)
    err, naive = np.array(err), np.array(naive)
    lateral = np.sqrt(np.mean(err[:, :2] ** 2))
    assert lateral <= 0.005
    assert np.sqrt(np.mean(err[:, 2] ** 2)) <= 0.05
    # The naive ellipse-centre estimate is biased off axis, far beyond the exact one.
    assert np.sqrt(np.mean(naive[:, :2] ** 2)) > 5 * lateral


def test_clutter_and_blur():
    cam = Camera.ideal(dist=DIST)
    c = np.array([12.0, -8.0, 180.0])
    img = render_sphere(cam, c, D, noise_sigma=2.0, blur_sigma=1.2, clutter=True,
                        rng=np.random.default_rng(1))
    m = measure_sphere(img, cam, D)
    assert m.ok
    assert np.linalg.norm(m.xyz[:2] - c[:2]) < 0.005 and abs(m.xyz[2] - c[2]) < 0.05


BAD = {
    "no sphere": lambda cam, rng: np.full((cam.height, cam.width), 40, np.uint8),
    "cut by border": lambda cam, rng: render_sphere(cam, [58.0, 0.0, 170.0], D, noise_sigma=2, rng=rng),
    "two spheres": lambda cam, rng: np.maximum(
        render_sphere(cam, [-25.0, 0.0, 190.0], D, rng=rng),
        render_sphere(cam, [25.0, 0.0, 190.0], D, noise_sigma=2, rng=rng)),
    "saturated": lambda cam, rng: render_sphere(cam, [0.0, 0.0, 170.0], D, foreground=255,
                                                background=0, noise_sigma=0, rng=rng),
    "wrong apparent size": lambda cam, rng: render_sphere(cam, [0.0, 0.0, 170.0], 2.0, noise_sigma=2, rng=rng),
}


@pytest.fixture(scope="module")
def camera_file(tmp_path_factory):
    p = tmp_path_factory.mktemp("cam") / "cam.yaml"
    camera_to_file(Camera.ideal(dist=DIST), p)
    return p


@pytest.mark.parametrize("case", list(BAD))
def test_bad_images_statuses(case):
    cam = Camera.ideal(dist=DIST)
    img = BAD[case](cam, np.random.default_rng(0))
    st = DetectSettings(z_range=(100.0, 400.0))
    m = measure_sphere(img, cam, D, st)
    assert m.status == case and not m.ok
    assert np.all(np.isnan(m.xyz))


def test_cli_measure_batch_with_bad_images(tmp_path, camera_file, capsys):
    cam = camera_from_file(camera_file)
    rng = np.random.default_rng(3)
    names, truth = [], {}
    for k, c in enumerate(field_positions(rng, 3)):
        p = tmp_path / f"good{k}.png"
        cv2.imwrite(str(p), render_sphere(cam, c, D, noise_sigma=2, rng=rng))
        names.append(p)
        truth[p.name] = c
    blank = tmp_path / "blank.png"
    cv2.imwrite(str(blank), BAD["no sphere"](cam, rng))
    garbage = tmp_path / "garbage.png"
    garbage.write_bytes(b"\x00\x01 not an image")
    out = tmp_path / "meas.csv"
    code = main(["measure", "--camera", str(camera_file), "--diameter", "25.4",
                 *map(str, names + [blank, garbage]), "--out", str(out)])
    assert code == 1  # some images failed
    err = capsys.readouterr().err
    assert "blank.png: no sphere" in err and "garbage.png: unreadable image" in err
    lines = out.read_text().splitlines()
    assert lines[0].startswith("image,x,y,z,edge_rms_px,status")
    rows = {l.split(",")[0].split("/")[-1]: l.split(",") for l in lines[1:]}
    for name, c in truth.items():
        r = rows[name]
        assert r[5] == "ok"
        np.testing.assert_allclose([float(v) for v in r[1:4]], c, atol=0.05)
    assert rows["blank.png"][5] == "no sphere" and rows["blank.png"][1] == ""
    # The joined campaign reads straight into symcal solve's reader.
    poses = tmp_path / "poses.csv"
    poses.write_text("image,kind,group,q1,q2,q3,q4,q5,q6,length\n" + "".join(
        f"{p.name},point,S1,{k},1,2,3,4,5,\n" for k, p in enumerate(names)))
    camp = tmp_path / "campaign.csv"
    assert main(["measure", "--camera", str(camera_file), "--diameter", "25.4", *map(str, names),
                 "--poses", str(poses), "--out", str(camp)]) == 0
    from symcal.measurements.campaign_csv import campaign_from_csv
    c = campaign_from_csv(camp, n_joints=6)
    assert c.n_rows == 3 and list(c.q[:, 0]) == [0.0, 1.0, 2.0]
    # A distance pair whose second image failed is left out, with a warning and exit 1.
    with poses.open("a") as fh:
        fh.write(f"{names[0].name.replace('good0', 'pairA')},distance,D1,0,0,0,0,0,0,100\n")
        fh.write("blank.png,distance,D1,1,1,1,1,1,1,100\n")
    (tmp_path / "pairA.png").write_bytes(names[0].read_bytes())
    capsys.readouterr()
    code = main(["measure", "--camera", str(camera_file), "--diameter", "25.4", *map(str, names),
                 str(tmp_path / "pairA.png"), str(blank), "--poses", str(poses), "--out", str(camp)])
    assert code == 1
    assert "group D1 left out of the campaign: 1 of its 2 images measured" in capsys.readouterr().err
    assert campaign_from_csv(camp, n_joints=6).n_rows == 3


def test_camera_file_errors(tmp_path):
    p = tmp_path / "cam.json"
    camera_to_file(Camera.ideal(), p)
    back = camera_from_file(p)
    np.testing.assert_array_equal(back.K, Camera.ideal().K)
    fs = cv2.FileStorage(str(tmp_path / "bad.yaml"), cv2.FILE_STORAGE_WRITE)
    fs.write("camera_matrix", np.eye(3))
    fs.release()
    with pytest.raises(InputError, match="missing key 'distortion_coefficients'"):
        camera_from_file(tmp_path / "bad.yaml")
    with pytest.raises(InputError, match="no such camera file"):
        camera_from_file(tmp_path / "none.yaml")


def test_centring_loop_converges():
    """The paper's centring loop, simulated: measure, move, repeat."""
    cam = Camera.ideal(dist=DIST)
    rng = np.random.default_rng(9)
    sphere = np.array([25.0, -18.0, 230.0])  # camera-frame position at the start
    standoff = 170.0
    for it in range(8):
        m = measure_sphere(render_sphere(cam, sphere, D, noise_sigma=2, rng=rng), cam, D)
        assert m.ok
        t = centring_motion(m.xyz, standoff)
        # The robot executes 90% of the commanded motion, with 5 um of noise.
        sphere = sphere - 0.9 * t + rng.normal(0, 0.005, 3)
        if np.linalg.norm(sphere[:2]) < 0.01 and abs(sphere[2] - standoff) < 0.05:
            break
    assert np.linalg.norm(sphere[:2]) < 0.01 and abs(sphere[2] - standoff) < 0.05
    assert it < 7


SHADINGS = [
    ("coaxial, dark table", dict(shading={"light": "coaxial", "ambient": 0.1, "diffuse": 0.9},
                                 background=20)),
    ("coaxial + highlight", dict(shading={"light": "coaxial", "ambient": 0.3, "diffuse": 0.5,
                                          "specular": 0.6, "shininess": 60}, background=20)),
    ("side light", dict(shading={"light": (0.7, 0.2, -0.7), "ambient": 0.25, "diffuse": 0.75},
                        background=25)),
    ("side light, textured table", dict(shading={"light": (0.7, 0.2, -0.7), "ambient": 0.25,
                                                 "diffuse": 0.75}, background=60, texture=6)),
    ("side light, 2 px blur", dict(shading={"light": (0.7, 0.2, -0.7), "ambient": 0.25,
                                            "diffuse": 0.75}, background=25, blur_sigma=2.0)),
    ("soft shading 5%", dict(shading={"light": "coaxial", "ambient": 0.95, "diffuse": 0.05},
                             background=30)),
    ("soft shading 10%", dict(shading={"light": "coaxial", "ambient": 0.9, "diffuse": 0.1},
                              background=30)),
    ("low contrast", dict(shading={"light": "coaxial", "ambient": 0.05, "diffuse": 0.95},
                          background=60, foreground=120)),
    # the shadowed side of the limb as dark as the table, the lit side 180 above it
    ("side light, one side lost", dict(shading={"light": (0.7, 0.2, -0.7), "ambient": 0.1,
                                                "diffuse": 0.9}, background=20)),
]


@pytest.mark.parametrize("name, kw", SHADINGS, ids=[s[0] for s in SHADINGS])
def test_shaded_spheres_are_never_confidently_wrong(name, kw):
    """A shaded sphere is either measured within 15 um laterally and 150 um in depth, or
    refused with a status of its own (the flat-disc edge model does not hold): never a wrong
    centre marked ok."""
    cam = Camera.ideal(dist=DIST)
    rng = np.random.default_rng(5)
    for c in field_positions(rng, 4):
        m = measure_sphere(render_sphere(cam, c, D, noise_sigma=2.0, rng=rng, **kw), cam, D)
        if m.ok:
            e = (m.xyz - c) * 1000
            assert np.hypot(e[0], e[1]) <= 15 and abs(e[2]) <= 150, (name, e)
        else:
            assert m.status in ("shaded sphere", "low contrast", "uncertain", "blurred"), m.status


def test_noisy_flat_discs_are_not_called_shaded():
    cam = Camera.ideal()
    rng = np.random.default_rng(3)
    for fg, bg, noise, blur in ((70, 30, 8, 0), (60, 30, 6, 2.0), (200, 120, 10, 1)):
        c = np.array([5.0, -3.0, 170.0])
        m = measure_sphere(render_sphere(cam, c, D, foreground=fg, background=bg,
                                         noise_sigma=noise, blur_sigma=blur, rng=rng), cam, D)
        assert m.ok and np.hypot(*(m.xyz - c)[:2]) < 0.02, (fg, bg, m.status)


@pytest.mark.parametrize("light", ["coaxial", (0.7, 0.2, -0.7)], ids=["coaxial", "side"])
def test_the_limb_model_measures_shaded_spheres(light):
    """Shading of 10-30% of the sphere's level (beyond the flat-disc model): measured `ok`, to
    5 um laterally and 60 um in depth, where the flat-disc edge was off by 10-25 um and
    100-250 um."""
    cam = Camera.ideal(dist=DIST)
    rng = np.random.default_rng(8)
    for diffuse, c in zip((0.1, 0.2, 0.3), field_positions(rng, 3)):
        img = render_sphere(cam, c, D, noise_sigma=2.0, rng=rng, background=30,
                            shading={"light": light, "ambient": 1 - diffuse, "diffuse": diffuse})
        m = measure_sphere(img, cam, D)
        assert m.ok, (diffuse, m.status)
        e = (m.xyz - c) * 1000
        assert np.hypot(e[0], e[1]) <= 5 and abs(e[2]) <= 60, (diffuse, e)


@pytest.mark.parametrize("ambient, background, step", [(0.3, 20, 40.0), (0.45, 30, 60.0),
                                                       (0.1, 20, 0.0)])
def test_the_rim_contrast_is_the_step_at_the_silhouette(ambient, background, step):
    """Under a coaxial light Lambert's term is zero at the limb, so the step at the
    silhouette is the ambient level less the table's, ``ambient * 200 - background``,
    however bright the disc's middle. The limb model reports that step as the rim contrast,
    to 10% (or 3 grey levels); a limb that fades into the table (no step) is `low contrast`,
    not a centre placed on nothing."""
    cam = Camera.ideal(dist=DIST)
    rng = np.random.default_rng(11)
    for c in field_positions(rng, 2):
        img = render_sphere(cam, c, D, noise_sigma=2.0, rng=rng, background=background,
                            shading={"light": "coaxial", "ambient": ambient,
                                     "diffuse": 1 - ambient})
        m = measure_sphere(img, cam, D)
        assert abs(m.contrast - step) <= max(0.1 * step, 3.0), (m.contrast, step)
        assert (m.status == "low contrast") == (step < DetectSettings().min_contrast), m.status


def test_a_side_lit_sphere_is_measured_on_its_dark_limb():
    """A hard side light leaves one side of the limb at the ambient level only, 25 grey
    levels above the table, while the lit side is 200 above it: the silhouette is found by
    its departure from the table's noise there too (a share of the disc's contrast stopped
    at the terminator, 30 px inside). Measured `ok` to 5 um laterally and 60 um in depth."""
    cam = Camera.ideal(dist=DIST)
    rng = np.random.default_rng(0)
    kw = dict(shading={"light": (0.7, 0.2, -0.7), "ambient": 0.25, "diffuse": 0.75},
              background=25)
    ok = 0
    for c in field_positions(rng, 4):
        m = measure_sphere(render_sphere(cam, c, D, noise_sigma=2.0, rng=rng, **kw), cam, D)
        if m.ok:
            ok += 1
            e = (m.xyz - c) * 1000
            assert np.hypot(e[0], e[1]) <= 5 and abs(e[2]) <= 60, e
    assert ok >= 3, ok


def test_the_limb_models_bounded_step_is_the_constrained_least_squares():
    """Where the free fit's step at the silhouette has the sign opposite to the sphere's
    contrast, the limb model's residual is that of the fit without a step: checked against
    numpy's lstsq on each ray, with and without the step's column."""
    from symcal.vision.limb import _limb_basis, _limb_rss, _polarity

    rng = np.random.default_rng(2)
    t = np.arange(-16, 16.01, 0.5)
    grid = np.arange(-2.0, 2.01, 0.5)
    # rays: a limb rising out of a negative step, a positive step, and noise
    u = np.clip(-t, 0, None)
    prof = np.stack([10 + 30 * np.sqrt(u) - 12 * (t < 0), 10 + 20 * (t < 0) + 5 * np.sqrt(u),
                     10 + 25 * np.sqrt(u)]) + rng.normal(0, 1, (3, len(t)))
    PP = np.sum(prof * prof, axis=1)
    rss = _limb_rss(prof, t, 0.8, grid, PP)
    B = _limb_basis(t, 0.8, grid)
    pol = _polarity(prof)
    for g in range(len(grid)):
        for r in range(len(prof)):
            coef, res, *_ = np.linalg.lstsq(B[g], prof[r], rcond=None)
            if coef[2] * pol[r] < 0:
                _, res, *_ = np.linalg.lstsq(B[g][:, [0, 1, 3, 4]], prof[r], rcond=None)
            assert rss[g, r] == pytest.approx(res[0], rel=1e-9, abs=1e-6)


def test_the_cone_of_half_a_rim_gives_the_exact_centre():
    """The sphere's three coordinates from the tangent rays of half its rim, exactly (a
    general conic's five are barely fixed by half a rim), from a start 5 mm away; with noise
    on the whole rim, the same centre as the conic's to within its noise."""
    from symcal.vision.conic import fit_cone

    c = np.array([20.0, -15.0, 170.0])
    R = D / 2
    n = c / np.linalg.norm(c)
    e1 = np.cross(n, [0.0, 1.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(n, e1)
    alpha = np.arcsin(R / np.linalg.norm(c))
    phi = np.linspace(0, 2 * np.pi, 720, endpoint=False)
    d = (np.cos(alpha) * n[None, :]
         + np.sin(alpha) * (np.cos(phi)[:, None] * e1 + np.sin(phi)[:, None] * e2))
    x, y = d[:, 0] / d[:, 2], d[:, 1] / d[:, 2]
    half = np.cos(phi) > 0
    got, keep = fit_cone(x[half], y[half], R, c + np.array([1.0, 1.0, 5.0]))
    assert keep.all() and np.allclose(got, c, atol=1e-9)
    rng = np.random.default_rng(4)
    xn, yn = x + rng.normal(0, 1e-5, len(x)), y + rng.normal(0, 1e-5, len(y))
    a, _ = fit_conic_robust(xn, yn)
    c_conic = centre_from_conic(a, R)
    got, _ = fit_cone(xn, yn, R, c_conic)
    assert np.linalg.norm(got - c) < 0.01 and np.linalg.norm(got - c_conic) < 0.01
