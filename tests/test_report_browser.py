"""Every kind of HTML report opened in headless Chromium at 1400x900.

Asserts what a reader sees first: the headline table and the solve-time figure inside
the first screen, no broken image, videos that decode (H.264, 1280x720). The screenshot
of each page is kept beside it (``screenshot.png``). Skipped where Debian's ``chromium``
is not installed (``apt-get install chromium``), except in CI (``CI`` set).
"""

from __future__ import annotations

import json
import re
import shutil
import subprocess
from pathlib import Path

import pytest
from conftest import needs_program
from PIL import Image

from sims.skidsteer.report import skidsteer_report
from workbench import api
from workbench.bench import bench

CHROMIUM = shutil.which("chromium")
WIDTH, HEIGHT = 1400, 900
FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--hide-scrollbars", "--mute-audio", f"--window-size={WIDTH},{HEIGHT}")



@pytest.fixture(autouse=True, scope="module")
def _chromium_installed() -> None:
    needs_program("chromium", "chromium")  # a skip here, a failure in CI

CHECK = """<script>
window.addEventListener('load', () => setTimeout(() => {
  const box = s => { const e = document.querySelector(s); if (!e) return null;
    const b = e.getBoundingClientRect(); return [b.left, b.top, b.right, b.bottom]; };
  document.documentElement.setAttribute('data-check', JSON.stringify({
    viewport: [window.innerWidth, window.innerHeight],
    headline: box('table.headline'), solve: box('img.solve-time'),
    images: document.images.length,
    broken: [...document.images].filter(i => !(i.complete && i.naturalWidth > 0)).map(i => i.alt),
    videos: [...document.querySelectorAll('video')].map(
      v => [v.error ? v.error.code : 0, v.videoWidth, v.videoHeight]),
  }));
}, 1500));
</script>"""


def _chromium(tmp: Path, *args: str) -> str:
    cmd = [str(CHROMIUM), *FLAGS, f"--user-data-dir={tmp / 'chromium-profile'}", *args]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=180)
    assert done.returncode == 0, done.stderr[-2000:]
    return done.stdout


def open_report(folder: Path, tmp: Path) -> dict:
    """Screenshot ``folder/report.html`` and return the in-page check of a copy of it."""
    page = api.report(folder)
    shot = folder / "screenshot.png"
    _chromium(tmp, f"--screenshot={shot}", page.as_uri())
    assert Image.open(shot).size == (WIDTH, HEIGHT)
    probe = folder / "report-check.html"
    probe.write_text(page.read_text().replace("</body>", CHECK + "</body>"))
    dom = _chromium(tmp, "--virtual-time-budget=20000", "--dump-dom", probe.as_uri())
    m = re.search(r"data-check=\"([^\"]*)\"", dom)
    assert m, dom[:500]
    return json.loads(m.group(1).replace("&quot;", '"').replace("&amp;", "&"))


def _first_screen(check: dict) -> None:
    """Inside the screenshot's 1400x900 (--dump-dom's window is as wide but less high)."""
    assert check["viewport"][0] == WIDTH
    for key in ("headline", "solve"):
        left, top, right, bottom = check[key]
        assert 0 <= left and right <= WIDTH and 0 <= top and bottom <= HEIGHT, (key, check)
    assert check["broken"] == [] and check["images"] >= 1


@pytest.fixture(scope="module")
def folders(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("reports")
    api.run("skidsteer-circle", controller="C3", duration=1.0, out=root / "run", plot=True,
            video=True)
    api.compare("skidsteer-circle", ["daqp", "osqp", "qpsolvers:daqp"], controller="C3",
                duration=1.0, out=root / "compare", plot=True)
    skidsteer_report(root / "demo", duration=0.5, set2_duration=0.5)
    api.sweep({"scenario": "skidsteer-circle", "controller": "C3", "duration": 0.3,
               "grid": {"backend": ["daqp", "osqp"], "ks": [0.0, 2.0]}}, root / "sweep",
              workers=1)
    bench("builtin", backends=["daqp", "osqp"], out=root / "bench")
    api.record("skidsteer-circle", root / "rec", controller="C2", duration=0.3)
    api.bench_recorded(root / "rec", backends=["daqp", "osqp"], out=root / "replay")
    return {k: root / k for k in ("run", "compare", "demo", "sweep", "bench", "replay")}


@pytest.mark.parametrize("kind", ["run", "compare", "demo", "sweep", "bench", "replay"])
def test_headline_and_solve_time_figure_on_the_first_screen(kind: str, folders, tmp_path) -> None:
    check = open_report(folders[kind], tmp_path)
    _first_screen(check)
    if kind == "run":  # the run's MP4 plays: H.264 decoded at 720p
        assert check["videos"] == [[0, 1280, 720]]
