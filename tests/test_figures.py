"""Tests of edgecut.report.figures: each plot returns a Figure with the expected axes, saves."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from matplotlib.figure import Figure

from edgecut.exceptions import InvalidValueError, ShapeError
from edgecut.medium import HMMFilter, MediumClassifier, SnapshotDataset, evaluate, trial_beliefs
from edgecut.report.figures import plot_classified_trace, plot_reliability, plot_summary_statistics


@pytest.fixture(scope="module")
def ds() -> SnapshotDataset:
    rng = np.random.default_rng(0)
    n = 30
    labels = np.array(["peel" if i % 2 else "pulp" for i in range(n)])
    snaps = rng.normal(0.0, 1.0, (n, 24, 7)) + (labels == "peel")[:, None, None] * 0.8
    snaps[1, 18:] = np.nan
    truth = np.where((labels == "peel")[:, None] & (np.arange(24) >= 10), 2, 1)
    truth[:, 0] = 0
    return SnapshotDataset(snaps, labels, np.arange(n), truth=truth)


@pytest.fixture(scope="module")
def clf(ds: SnapshotDataset) -> MediumClassifier:
    return MediumClassifier().fit_dataset(ds)


def _saves(fig: Figure, path: Path) -> None:
    fig.savefig(path, dpi=50)
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_summary_statistics_has_one_axis_per_joint(ds: SnapshotDataset, tmp_path: Path) -> None:
    fig = plot_summary_statistics(ds)
    assert isinstance(fig, Figure)
    assert len(fig.axes) == 7
    assert [ax.get_title() for ax in fig.axes] == [f"joint {i}" for i in range(1, 8)]
    assert len(fig.axes[0].lines) == 2  # pulp and peel means
    _saves(fig, tmp_path / "fig4.png")
    names = [f"j{i}" for i in range(7)]
    assert len(plot_summary_statistics(ds, joint_names=names, ncols=7).axes) == 7
    with pytest.raises(ShapeError, match="joint_names must have 7 names; got 2"):
        plot_summary_statistics(ds, joint_names=["a", "b"])
    with pytest.raises(InvalidValueError, match="ncols"):
        plot_summary_statistics(ds, ncols=0)


def test_classified_trace(ds: SnapshotDataset, clf: MediumClassifier, tmp_path: Path) -> None:
    assert ds.truth is not None
    fig = plot_classified_trace(clf, ds.snapshots[3], truth=ds.truth[3])
    assert isinstance(fig, Figure)
    assert len(fig.axes) == 6  # three joints, each with its Pr(peel) twin
    p = clf.proba_trace(ds.snapshots[3])
    twin = fig.axes[1] if fig.axes[1].get_ylabel() == "Pr(peel)" else fig.axes[3]
    np.testing.assert_allclose(twin.lines[0].get_ydata(), p)
    # one red background span per snapshot classified peel, on each joint's axis
    n_red = int(np.sum(p >= 0.5))
    n_truth = int(np.isin(ds.truth[3], ("pulp", "peel")).sum())
    assert len(fig.axes[0].patches) == n_red + n_truth
    _saves(fig, tmp_path / "fig5.png")
    belief = trial_beliefs(clf, ds.subset([3]), HMMFilter(0.05))[0]
    fig2 = plot_classified_trace(clf, ds.snapshots[3], joints=(0, 4), belief=belief)
    assert len(fig2.axes) == 4
    with pytest.raises(InvalidValueError, match=r"joints must be indices in \[0, 7\)"):
        plot_classified_trace(clf, ds.snapshots[3], joints=(0, 9))
    with pytest.raises(ShapeError, match=r"truth must have shape \(24,\)"):
        plot_classified_trace(clf, ds.snapshots[3], truth=ds.truth[3][:5])


def test_reliability(ds: SnapshotDataset, clf: MediumClassifier, tmp_path: Path) -> None:
    ev = evaluate(clf, ds)
    fig = plot_reliability(ev.label)
    assert isinstance(fig, Figure) and len(fig.axes) == 2
    _saves(fig, tmp_path / "rel.png")
    assert ev.truth is not None
    both = plot_reliability({"labels": ev.label, "truth": ev.truth.reliability})  # type: ignore[dict-item]
    assert len(both.axes) == 2 and len(both.axes[0].lines) == 3  # diagonal + two curves
    with pytest.raises(InvalidValueError, match="must be a Reliability"):
        plot_reliability({"x": 3})  # type: ignore[dict-item]


def test_figures_do_not_use_pyplot() -> None:
    code = (
        "import sys, edgecut.report.figures\n"
        "assert 'matplotlib.pyplot' not in sys.modules, 'pyplot imported'\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True)
