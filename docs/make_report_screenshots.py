"""Screenshots of two calibration reports for the docs (gallery, how-to report): the demo, and a real Panda (panda_3).

Run from the repository: ``python docs/make_report_screenshots.py``. Needs Debian's
Chromium and Playwright (``pip install ".[test]"``). Writes ``docs/report_demo.png``,
``docs/report_panda3.png`` (the top of each page at 820 px wide) and, beside them,
the two reports' page counts when printed on A4.
"""

from __future__ import annotations

import io
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

DOCS = Path(__file__).resolve().parent
FLAGS = ["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync"]


def run(*args, cwd):
    subprocess.run(["symcal", *args], cwd=cwd, check=True, stdout=subprocess.DEVNULL)


def reports(work: Path) -> dict:
    run("demo", "--out", "demo", "--report", "demo_report.html", cwd=work)
    mukca = subprocess.run(["symcal", "data", "path", "mukca"], cwd=DOCS, check=True,
                           capture_output=True, text=True).stdout.strip()
    run("urdf", "import", f"{mukca}/urdf/panda.urdf", "--tip", "ball_link", "--out",
        "robot.toml", cwd=work)
    run("import", "mukca", f"{mukca}/data/panda_3", "--spacing", "50", "--out", "c.csv",
        cwd=work)
    run("split", "c.csv", "--train", "0.7", "--seed", "0", "--out-train", "a.csv",
        "--out-test", "b.csv", cwd=work)
    run("solve", "--model", "robot.toml", "--data", "a.csv", "--out", "r.json", "--model-out",
        "cal.toml", "--quiet", cwd=work)
    run("evaluate", "--model", "cal.toml", "--data", "b.csv", "--json", "heldout.json",
        cwd=work)
    run("evaluate", "--model", "robot.toml", "--data", "b.csv", "--json",
        "heldout_nominal.json", cwd=work)
    run("report", "--result", "r.json", "--model", "robot.toml", "--data", "a.csv",
        "--evaluate", "heldout.json", "heldout_nominal.json", "--out", "panda3_report.html",
        cwd=work)
    return {"report_demo.png": work / "demo_report.html",
            "report_panda3.png": work / "panda3_report.html"}


def main() -> int:
    from PIL import Image
    from playwright.sync_api import sync_playwright
    from pypdf import PdfReader

    exe = shutil.which("chromium")
    if exe is None:
        print("Chromium not found (Debian: apt-get install chromium)", file=sys.stderr)
        return 2
    with tempfile.TemporaryDirectory() as tmp, sync_playwright() as p:
        pages = reports(Path(tmp))
        browser = p.chromium.launch(executable_path=exe, args=FLAGS)
        for name, html in pages.items():
            page = browser.new_page(viewport={"width": 820, "height": 1000})
            page.goto(html.resolve().as_uri(), wait_until="load")
            shot = Image.open(io.BytesIO(page.screenshot(full_page=True))).convert("RGB")
            n_pages = len(PdfReader(io.BytesIO(page.pdf(format="A4"))).pages)
            top = shot.crop((0, 0, shot.width, min(shot.height, 2200)))
            top.quantize(colors=128).save(DOCS / name, optimize=True)
            print(f"{name}: {html.name} {html.stat().st_size / 1e6:.2f} MB, full page "
                  f"{shot.width}x{shot.height} px, {n_pages} A4 pages")
        browser.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
