"""The report renders in a real browser: headless Chromium takes a screenshot of report.html.

Needs Debian's ``chromium`` package (``/usr/bin/chromium``); the CI script installs it with
``apt-get install -y chromium``. Without it the test is skipped.
"""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from edgecut.report import write_report

Image = pytest.importorskip("PIL.Image", reason="reading the screenshot needs Pillow")

WIDTH, HEIGHT = 1280, 2000


def _chromium() -> str:
    for candidate in ("/usr/bin/chromium", shutil.which("chromium")):
        if candidate and Path(candidate).is_file():
            return candidate
    pytest.skip(
        "chromium is not installed (Debian package 'chromium'; the CI script installs it "
        "with `apt-get install -y chromium`)"
    )


RESULTS: dict[str, Any] = {
    "edgecut_version": "0.1.0-browser",
    "seed": 7,
    "config": {"name": "paper", "seed": 7},
    "wall_s": 3600.0,
    "nominal": {"trials": 10, "success": 3, "failures": {"stuck_in_peel": 6, "segment_torn": 1}},
    "open_loop": {"trials": 111, "success": 52, "failures": {"stuck_in_peel": 50, "aborted": 9}},
    "closed_loop": {"trials": 50, "success": 38, "failures": {"stuck_in_peel": 12}},
    "classifier": {
        "validation": {"tp": 700, "fn": 404, "fp": 290, "tn": 766},
        "test": {"tp": 170, "fn": 70, "fp": 60, "tn": 204, "roc_auc": 0.79},
        "C": 1.0,
        "feature_map": "paper",
    },
    "paired": {
        "n": 50,
        "rows": {
            "open_loop": {"trials": 50, "success": 24, "failures": {"stuck_in_peel": 26}},
            "paper": {"trials": 50, "success": 37, "failures": {"stuck_in_peel": 13}},
        },
        "mcnemar": {"paper_vs_open_loop": {"b": 15, "c": 2}},
    },
}


@pytest.fixture(scope="module")
def screenshot(tmp_path_factory: pytest.TempPathFactory) -> np.ndarray:
    chromium = _chromium()
    tmp = tmp_path_factory.mktemp("browser")
    files = write_report(RESULTS, {}, tmp / "report", render=False)
    shot = tmp / "shot.png"
    cmd = [
        chromium,
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-quic",
        "--no-first-run",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        f"--user-data-dir={tmp / 'profile'}",
        f"--screenshot={shot}",
        f"--window-size={WIDTH},{HEIGHT}",
        files.html.resolve().as_uri(),
    ]
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    assert proc.returncode == 0, f"chromium failed ({proc.returncode}): {proc.stderr[-2000:]}"
    assert shot.is_file(), f"chromium wrote no screenshot: {proc.stderr[-2000:]}"
    return np.asarray(Image.open(shot).convert("RGB"))


def test_screenshot_is_not_blank(screenshot: np.ndarray) -> None:
    assert screenshot.shape == (HEIGHT, WIDTH, 3)
    gray = screenshot.astype(np.float64).mean(axis=2)
    assert gray.std() > 15.0, f"the page looks blank (pixel std {gray.std():.1f})"
    colours = np.unique(screenshot.reshape(-1, 3), axis=0)
    assert len(colours) > 200, f"only {len(colours)} distinct colours"
    dark = np.mean(gray < 100)
    assert 0.005 < dark < 0.5, f"text coverage {dark:.3f} is implausible"


def test_the_embedded_figure_is_drawn(screenshot: np.ndarray) -> None:
    # The success-rate bars are matplotlib's tab:blue: only a decoded, displayed base64
    # PNG puts such pixels on the page (the text and tables are grey on white).
    rgb = screenshot.astype(np.int64)
    r, g, b = rgb[..., 0], rgb[..., 1], rgb[..., 2]
    blue = (b > 150) & (b - r > 70) & (b - g > 25)
    assert int(blue.sum()) > 2000, f"{int(blue.sum())} bar-blue pixels: the figure is missing"
