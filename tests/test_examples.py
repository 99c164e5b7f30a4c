"""The examples run as a user would run them: as scripts, with the installed package."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


@pytest.mark.parametrize(
    ("script", "expected"),
    [
        ("fit_dmp.py", ["reproduction RMSE"]),
        ("gain_schedules.py", []),
        (
            "closed_loop.py",
            ["open loop:", "classifier: median belief", "paper:", "robust:"],
        ),
    ],
)
def test_example_writes_its_figure(tmp_path: Path, script: str, expected: list[str]) -> None:
    out = tmp_path / "figure.png"
    done = subprocess.run(
        [sys.executable, str(EXAMPLES / script), str(out)],
        capture_output=True,
        text=True,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    for text in [*expected, f"saved {out}"]:
        assert text in done.stdout
    assert out.stat().st_size > 10_000
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_the_gym_search_example_runs_in_its_quick_form(tmp_path: Path) -> None:
    pytest.importorskip("gymnasium")
    out = tmp_path / "curve.png"
    done = subprocess.run(
        [sys.executable, str(EXAMPLES / "gym_search.py"), str(out), "--quick"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    for text in ["open loop:", "generation 1:", "generation 2:", "steps/s", f"saved {out}"]:
        assert text in done.stdout
    assert out.stat().st_size > 10_000
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
