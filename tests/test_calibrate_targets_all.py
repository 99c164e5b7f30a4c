"""A targets file of every published number: Table II fitted, the validation confusion, a check."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from typer.testing import CliRunner

from edgecut.calibrate.targets import load_targets, targets_from_dict
from edgecut.cli import app
from edgecut.config import config_dir
from edgecut.exceptions import ConfigError

ALL = config_dir() / "targets" / "paper-all.toml"


def test_every_published_number_is_a_target_and_the_early_failures_the_check() -> None:
    t = load_targets(ALL)
    obs = t.observed()
    assert obs["table1.validation_sensitivity"] == pytest.approx(673 / 1104)
    assert obs["table1.validation_specificity"] == pytest.approx(750 / 1056)
    assert obs["closed_loop.success"] == pytest.approx(0.72)
    fitted = t.fitted()
    assert "closed_loop.success" in fitted  # Table II is fitted here
    assert "closed_loop.early_peel_failures" not in fitted  # ... and this is the check
    assert t.held_out("closed_loop.early_peel_failures")
    # The validation misclassification is a function of its sensitivity, specificity and
    # the class balance once the confusion is given: derived, not fitted twice.
    assert "table1.validation_misclassification" not in fitted
    assert {"table1.validation_sensitivity", "table1.validation_specificity"} <= set(fitted)


def test_the_held_out_targets_file_is_unchanged_by_the_new_keys() -> None:
    t = load_targets(config_dir() / "targets" / "paper.toml")
    assert "table1.validation_sensitivity" not in t.observed()
    assert "table1.validation_misclassification" in t.fitted()
    assert not any(n.startswith("closed_loop") for n in t.fitted())


BASE = {"dataset": {"success": 55}, "table1": {"validation_misclassification": 0.34}}


@pytest.mark.parametrize(
    ("change", "match"),
    [
        ({"check": ["closed_loop.success"]}, r"check\[0\].*must name a statistic this file gives"),
        (
            {"table1": {"validation_confusion": [[673, 431], [306, 750]],
                        "validation_misclassification": 0.30}},
            r"validation_misclassification.*must agree with validation_confusion's 0\.3412",
        ),
        (
            {"table1": {"validation_confusion": [[0, 0], [306, 750]]}},
            r"validation_confusion\[0\].*holds no sample",
        ),
        ({"table1": {"validation_confusion": [[1, 2, 3], [4, 5]]}}, "must be 2 rows"),
    ],
)  # fmt: skip
def test_a_bad_check_or_validation_confusion_names_its_key(change: dict, match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        targets_from_dict({**BASE, **change})


@pytest.mark.slow
def test_calibrate_quick_runs_on_every_published_number(tmp_path: Path) -> None:
    # The paper-consistent calibration's files: every published number, the hold's four
    # mechanisms, the paper's design of 4 segments a fruit.
    out = tmp_path / "cal"
    args = ["--targets", str(ALL), "--priors", str(config_dir() / "priors" / "mechanisms.toml")]
    args += ["--config", str(config_dir() / "calibrated" / "base-sessions.toml")]
    res = CliRunner().invoke(
        app, ["calibrate", "--quick", *args, "--out", str(out), "--workers", "2"]
    )
    assert res.exit_code == 0, res.output
    summary = json.loads((out / "summary.json").read_text())
    assert len(summary["model_probability"]) == 4
    for m, noise in summary["noise"].items():  # each count's design effect, each side
        assert len(noise["icc"]) == len(noise["obs_design"]) == len(summary["fitted"]), m
        assert min(noise["obs_design"]) >= 1.0 and min(noise["sim_design"]) >= 1.0
    # (the quick noise study's 2 replicates are too few for the design check's variance)
    assert set(summary["design_check"]) == set(summary["model_probability"])
    world = (out / "representative.toml").read_text()
    assert "# Conditioned on: targets 'paper-all'" in world
    assert "4 segments of each fruit in turn" in world and "segments_per_fruit = 4" in world
    assert "closed_loop.success" in summary["fitted"]
    check = summary["predictive"]["closed_loop.early_peel_failures"]
    assert check["held_out"] and not check["fitted"]
    # Table II's probability is stated whether it is fitted or held out.
    assert set(summary["tail_probability"]) == {
        "closed_loop.success",
        "closed_loop.early_peel_failures",
    }
