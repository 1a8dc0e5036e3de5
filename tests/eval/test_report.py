"""The report on hand-written results: figures as arrays, and the HTML opened in headless Chromium."""

import base64
import re
import subprocess
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from eval.aggregate import MAIN_HEADERS, summary_table
from eval.cli import main
from eval.figures import metric_bars, traffic_scatter
from eval.report import write_report
from tests.eval.handmade import error_row, row, write_results

CHROMIUM = Path("/usr/bin/chromium")
CHROMIUM_FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                  "--disable-background-networking", "--disable-component-update", "--disable-sync")
ROWS = [
    row(s, p, traffic, seed, progress=prog, success=prog > 0.9, collision=prog < 0.5,
        collisions=int(prog < 0.5), risk_factor=0.5 - prog / 2)
    for s, base in (("A", 1.0), ("B", 0.7), ("C", 0.4))
    for p, drop in (("pdm", 0.0), ("idm", 0.2))
    for traffic, shift in (("replay", 0.0), ("reactive", 0.1))
    for seed in (0, 1)
    for prog in [float(np.clip(base - drop + shift - 0.05 * seed, 0, 1))]
] + [error_row("D", "pdm", "replay", 0)]


def _not_blank(image: np.ndarray) -> bool:
    return image.ndim == 3 and image.shape[2] == 3 and len(np.unique(image.reshape(-1, 3), axis=0)) > 10


def test_figures_are_rgb_arrays_with_content():
    rows = pd.DataFrame(ROWS)
    assert _not_blank(metric_bars(summary_table(rows), "fam"))
    assert _not_blank(traffic_scatter(rows, "progress"))


def _chromium(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    profile = cwd / "chromium-profile"
    return subprocess.run([str(CHROMIUM), *CHROMIUM_FLAGS, f"--user-data-dir={profile}", *args],
                          capture_output=True, text=True, timeout=90, cwd=cwd)


def test_html_report_shows_the_table_in_a_browser(tmp_path):
    results = write_results(tmp_path / "results", ROWS)
    assert main(["report", str(results), "--snapshots", "0"]) == 0
    html_path = results / "report" / "report.html"
    html = html_path.read_text()
    for header in MAIN_HEADERS:
        assert f"<th>{header}</th>" in html
    images = re.findall(r"src='data:image/png;base64,([^']+)'", html)
    assert len(images) >= 3  # bars, two scatters
    assert all(base64.b64decode(i).startswith(b"\x89PNG") for i in images)
    md = (results / "report" / "report.md").read_text()
    assert "| Dataset | Planner | Traffic | Progress rate (%)" in md
    assert all((results / "report" / link).is_file() for link in re.findall(r"\]\((figures/[^)]+)\)", md))
    assert "EpisodeTimeout" in html  # the error row is listed

    if not CHROMIUM.is_file():
        pytest.skip("Chromium is not installed (make browser installs it)")
    png = tmp_path / "report.png"
    shot = _chromium(f"--screenshot={png}", "--window-size=1280,2000", html_path.as_uri(), cwd=tmp_path)
    assert png.is_file(), shot.stderr[-2000:]
    import imageio.v3 as iio

    image = iio.imread(png)[..., :3]
    assert image.shape[:2] == (2000, 1280) and png.stat().st_size > 20_000
    assert len(np.unique(image.reshape(-1, 3), axis=0)) > 50  # text, tables and plots, not one colour
    dom = _chromium("--dump-dom", html_path.as_uri(), cwd=tmp_path).stdout
    assert "Progress rate (%)" in dom and "MDBC (m)" in dom
    assert re.search(r"<td>pdm</td><td>reactive</td><td>[0-9.]+ ± [0-9.]+</td>", dom)


def test_report_of_a_batch_where_every_episode_failed(tmp_path):
    results = write_results(tmp_path, [error_row("A", "pdm", "replay", 0), error_row("A", "pdm", "reactive", 0)])
    html_path, _ = write_report(results, snapshots=2)
    html = html_path.read_text()
    assert "Errors (2)" in html and "<td>-</td>" in html  # the table says there is no value
