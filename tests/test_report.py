"""symcal report: one self-contained page, its verdict first, bad input refused; and a real
browser (Debian's Chromium, driven by Playwright) that renders and prints it."""

import base64
import hashlib
import html.parser
import io
import json
import re
import shutil
from pathlib import Path

import numpy as np
import pytest

from symcal.cli.main import main

MUKCA = Path(__file__).resolve().parents[2] / "shared" / "data" / "mukca"
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")


class _Refs(html.parser.HTMLParser):
    """Every URL-bearing attribute and CSS url() of a page, and its <img> data."""

    def __init__(self):
        super().__init__()
        self.refs, self.images, self.title, self._in_title = [], [], "", False

    def handle_starttag(self, tag, attrs):
        for k, v in attrs:
            if k in ("src", "href", "srcset", "data", "poster", "action") and v is not None:
                self.refs.append(v)
            if k == "style" and v and "url(" in v:
                self.refs.append(v)
        if tag == "img":
            self.images.append(dict(attrs).get("src", ""))
        self._in_title = tag == "title"

    def handle_endtag(self, tag):
        self._in_title = False

    def handle_data(self, data):
        if self._in_title:
            self.title += data


def external_refs(page: str) -> list:
    p = _Refs()
    p.feed(page)
    refs = [r for r in p.refs if not r.startswith(("data:", "#"))]
    refs += re.findall(r"url\((?!['\"]?data:)[^)]*\)", page)
    refs += re.findall(r"@import", page)
    return refs


def parse(page: str) -> _Refs:
    p = _Refs()
    p.feed(page)
    return p


@pytest.fixture(scope="module")
def demo_report(tmp_path_factory):
    d = tmp_path_factory.mktemp("demo")
    assert main(["demo", "--out", str(d / "out"), "--report", str(d / "report.html")]) == 0
    return d


def test_demo_report_is_one_self_contained_file(demo_report):
    page = (demo_report / "report.html").read_text()
    assert len(page.encode()) < 3e6
    assert external_refs(page) == []
    p = parse(page)
    assert p.title.startswith("calibrated:")
    # every figure is a PNG that decodes (its IHDR says a real size)
    assert len(p.images) >= 5
    for src in p.images:
        raw = base64.b64decode(src.split(",", 1)[1])
        assert raw[:8] == b"\x89PNG\r\n\x1a\n"
        w, h = int.from_bytes(raw[16:20], "big"), int.from_bytes(raw[20:24], "big")
        assert 200 < w < 2000 and 100 < h < 2000
    for section in ("Data", "Parameters", "Identifiability", "Accuracy", "Provenance"):
        assert f"<h2>{section}</h2>" in page
    # provenance: the data file's hash as recorded at the solve, and the same file now
    r = json.loads((demo_report / "out" / "result.json").read_text())
    sha = hashlib.sha256((demo_report / "out" / "campaign.csv").read_bytes()).hexdigest()
    assert r["provenance"]["files"]["data"]["sha256"] == sha and sha in page
    assert "same file as at the solve" in page
    # the ISO 9283 rows of the verification
    assert "ISO 9283 distance accuracy AD (7.5.1)" in page


def test_report_of_a_not_identifiable_result_says_so_first(tmp_path, capsys):
    c, r, out = tmp_path / "c.csv", tmp_path / "r.json", tmp_path / "report.html"
    assert main(["simulate", "--model", "tx60", "--out", str(c), "--truth",
                 str(tmp_path / "t.json"), "--pairs", "0", "--seed", "1"]) == 0
    assert main(["solve", "--model", "tx60", "--data", str(c), "--out", str(r),
                 "--quiet"]) == 1
    capsys.readouterr()
    assert main(["report", "--result", str(r), "--model", "tx60", "--data", str(c),
                 "--out", str(out)]) == 0
    first = capsys.readouterr().out.splitlines()[0]
    assert first.startswith("verdict: not identifiable")
    page = out.read_text()
    assert parse(page).title.startswith("not identifiable:")
    assert "a global length scale" in page and "Do not use this model" in page
    assert external_refs(page) == []


def test_report_of_a_poor_fit_says_so_first(tmp_path, capsys):
    """Noise of 0.2 mm solved as if it were 0.02 mm: the verdict is poor fit."""
    c, r, out = tmp_path / "c.csv", tmp_path / "r.json", tmp_path / "report.html"
    assert main(["simulate", "--model", "tx60", "--out", str(c), "--truth",
                 str(tmp_path / "t.json"), "--sigma", "0.2", "--seed", "2"]) == 0
    assert main(["solve", "--model", "tx60", "--data", str(c), "--out", str(r), "--sigma",
                 "0.02", "--quiet"]) == 1
    capsys.readouterr()
    assert main(["report", "--result", str(r), "--model", "tx60", "--out", str(out)]) == 0
    assert capsys.readouterr().out.splitlines()[0].startswith("verdict: poor fit")
    page = out.read_text()
    assert parse(page).title.startswith("poor fit:") and "Do not use this model" in page


def test_report_changed_data_is_flagged(tmp_path, demo_report):
    d = demo_report / "out"
    data = tmp_path / "campaign.csv"
    data.write_text((d / "campaign.csv").read_text() + "# an edit after the solve\n")
    out = tmp_path / "r.html"
    assert main(["report", "--result", str(d / "result.json"), "--model", "tx60", "--data",
                 str(data), "--out", str(out)]) == 0
    assert "CHANGED since the solve" in out.read_text()


@pytest.mark.parametrize("case", ["other model", "missing file", "missing folder", "not html",
                                  "data without model", "not a verify json"])
def test_report_bad_input_one_line_exit_2_no_file(tmp_path, demo_report, capsys, case):
    d = demo_report / "out"
    out = tmp_path / "report.html"
    args = ["report", "--result", str(d / "result.json"), "--model", "tx60", "--out", str(out)]
    if case == "other model":
        panda = tmp_path / "p.toml"
        assert main(["urdf", "import", str(MUKCA / "urdf" / "panda.urdf"), "--tip",
                     "ball_link", "--out", str(panda)]) == 0 if MUKCA.is_dir() else \
            pytest.skip("../shared/data/mukca not present")
        args[args.index("tx60")] = str(panda)
    elif case == "missing file":
        args[2] = str(tmp_path / "nope.json")
    elif case == "missing folder":
        out = tmp_path / "no" / "report.html"
        args[-1] = str(out)
    elif case == "not html":
        out = tmp_path / "report.pdf"
        args[-1] = str(out)
    elif case == "data without model":
        args = ["report", "--result", str(d / "result.json"), "--data", str(d / "campaign.csv"),
                "--out", str(out)]
    else:
        args += ["--verify", str(d / "result.json")]
    capsys.readouterr()
    assert main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("symcal: error:"), err
    assert not out.exists()
    assert not list(tmp_path.glob(".*.tmp"))


@pytest.mark.skipif(not MUKCA.is_dir(), reason="../shared/data/mukca not present")
def test_real_robot_report(tmp_path):
    """panda_3: urdf import, import mukca, split, solve, evaluate, report."""
    t = tmp_path
    assert main(["urdf", "import", str(MUKCA / "urdf" / "panda.urdf"), "--tip", "ball_link",
                 "--out", str(t / "robot.toml")]) == 0
    assert main(["import", "mukca", str(MUKCA / "data" / "panda_3"), "--spacing", "50",
                 "--out", str(t / "c.csv")]) == 0
    assert main(["split", str(t / "c.csv"), "--train", "0.7", "--seed", "0", "--out-train",
                 str(t / "a.csv"), "--out-test", str(t / "b.csv")]) == 0
    assert main(["solve", "--model", str(t / "robot.toml"), "--data", str(t / "a.csv"),
                 "--out", str(t / "r.json"), "--model-out", str(t / "cal.toml"),
                 "--quiet"]) == 0
    assert main(["evaluate", "--model", str(t / "cal.toml"), "--data", str(t / "b.csv"),
                 "--json", str(t / "e.json")]) == 0
    assert main(["report", "--result", str(t / "r.json"), "--model", str(t / "robot.toml"),
                 "--data", str(t / "a.csv"), "--evaluate", str(t / "e.json"), "--out",
                 str(t / "report.html")]) == 0
    page = (t / "report.html").read_text()
    assert len(page.encode()) < 3e6 and external_refs(page) == []
    e = json.loads((t / "e.json").read_text())
    assert f"{e['consistency_rms_mm']:.4f}" in page
    # the residual table per socket: the RMS of the used rows, recomputed by FK here
    from symcal.fit.result import result_from_json
    from symcal.kinematics.chain import Chain
    from symcal.kinematics.model_toml import load_model
    from symcal.measurements.campaign_csv import campaign_from_csv
    model = load_model(t / "robot.toml")
    r, c = result_from_json(t / "r.json"), campaign_from_csv(t / "a.csv")
    X = Chain(model.with_deviations(r.deviations())).tool_pose(c.q)[:, :3, 3]
    g = "frontcenter/0"
    rows = np.flatnonzero((c.group == g) & ~np.isin(c.line, r.residuals["rejected_lines"]))
    rms = np.sqrt(np.mean(np.sum((X[rows] - r.spheres[g]) ** 2, axis=1)))
    assert f"<td>{rms:.4f}</td>" in page


# -- the real browser -------------------------------------------------------------------------
def _browser():
    if CHROMIUM is None:
        pytest.skip("Chromium is not installed (Debian: apt-get install chromium): the browser "
                    "test cannot run here")
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        pytest.skip("playwright is not installed (pip install '.[test]')")
    return sync_playwright, CHROMIUM


FLAGS = ["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync"]


def test_chromium_renders_and_prints_the_demo_report(demo_report, tmp_path):
    sync_playwright, exe = _browser()
    from PIL import Image
    from pypdf import PdfReader

    url = (demo_report / "report.html").resolve().as_uri()
    requests = []
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=exe, args=FLAGS)
        page = browser.new_page(viewport={"width": 900, "height": 1200})
        page.on("request", lambda req: requests.append(req.url))
        page.goto(url, wait_until="load")
        images = page.evaluate("""() => Array.from(document.images).map(
            i => [i.complete, i.naturalWidth, i.naturalHeight, i.getBoundingClientRect().height])""")
        shot = page.screenshot(full_page=True)
        pdf = page.pdf(format="A4", print_background=True)
        browser.close()
    # no request leaves the file: only the page itself and its data: images
    assert all(u == url or u.startswith("data:") for u in requests), requests
    assert images and all(c and w > 0 and h > 0 and shown > 50 for c, w, h, shown in images)
    img = np.asarray(Image.open(io.BytesIO(shot)).convert("L"), float)
    assert img.shape[0] > 2000                      # the whole page, not one screen
    assert (img < 200).mean() > 0.03 and img.std() > 20  # not blank
    (tmp_path / "shot.png").write_bytes(shot)
    reader = PdfReader(io.BytesIO(pdf))
    assert 3 <= len(reader.pages) <= 12
    # no figure is cut across a page: each embedded image is drawn on exactly one page
    seen = {}
    for k, pg in enumerate(reader.pages):
        for im in pg.images:
            seen.setdefault(hashlib.sha256(im.data).hexdigest(), set()).add(k)
    assert len(seen) >= len(images) and all(len(v) == 1 for v in seen.values()), seen
