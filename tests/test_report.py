"""Tests of edgecut.report: statistics, tables, figures and the self-contained HTML report."""

from __future__ import annotations

import io
import math
import re
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure
from rich.console import Console
from scipy.stats import binomtest

from edgecut.campaign import TrialSpec, run_campaign_trial, trial_seed
from edgecut.config import Scenario
from edgecut.control import TwoPhaseSchedule, UncertaintyFeedback
from edgecut.dmp import CartesianDMP
from edgecut.exceptions import InvalidValueError
from edgecut.medium import MediumClassifier, SnapshotDataset
from edgecut.report import (
    PAPER,
    ReportFiles,
    edge_of_poses,
    mcnemar_exact,
    plot_paths,
    plot_success_rates,
    print_tables,
    tables_markdown,
    wilson_interval,
    write_report,
)
from edgecut.robot import Pose
from edgecut.sim import CuttingEnv, Fruit
from edgecut.trial import TrialRecord, run_trial

PNG = b"\x89PNG\r\n\x1a\n"


# ---------------------------------------------------------------------- statistics
def test_wilson_interval_known_value() -> None:
    lo, hi = wilson_interval(36, 50)
    assert lo == pytest.approx(0.5833, abs=1e-4)
    assert hi == pytest.approx(0.8253, abs=1e-4)


@pytest.mark.parametrize(
    ("k", "n"), [(0, 1), (1, 1), (0, 10), (2, 10), (55, 111), (36, 50), (7, 7), (0, 3), (10, 10)]
)
def test_wilson_interval_matches_the_formula_and_scipy(k: int, n: int) -> None:
    z = 1.959964
    p = k / n
    center = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z / (1 + z * z / n) * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    lo, hi = wilson_interval(k, n)
    assert lo == pytest.approx(max(0.0, center - half), abs=1e-12)
    assert hi == pytest.approx(min(1.0, center + half), abs=1e-12)
    ci = binomtest(k, n).proportion_ci(confidence_level=0.95, method="wilson")
    assert lo == pytest.approx(ci.low, abs=1e-6) and hi == pytest.approx(ci.high, abs=1e-6)
    assert 0.0 <= lo <= p <= hi <= 1.0


def test_wilson_interval_edges_and_errors() -> None:
    assert wilson_interval(0, 0) == (0.0, 1.0)
    assert wilson_interval(0, 20)[0] == 0.0
    assert wilson_interval(20, 20)[1] == 1.0
    narrow, wide = wilson_interval(36, 50, z=1.0), wilson_interval(36, 50, z=2.576)
    assert wide[0] < narrow[0] and narrow[1] < wide[1]
    with pytest.raises(InvalidValueError, match="k must be <= n; got k=5, n=3"):
        wilson_interval(5, 3)
    with pytest.raises(InvalidValueError, match="k must be a non-negative int; got -1"):
        wilson_interval(-1, 3)
    with pytest.raises(InvalidValueError, match="n must be a non-negative int; got True"):
        wilson_interval(1, True)
    with pytest.raises(InvalidValueError, match="z must be a positive number; got 0"):
        wilson_interval(1, 3, z=0)


def test_mcnemar_exact_known_values() -> None:
    assert mcnemar_exact(10, 2) == pytest.approx(0.0386, abs=1e-4)
    assert mcnemar_exact(10, 2) == pytest.approx(2 * 79 / 4096, rel=1e-12)
    assert mcnemar_exact(0, 0) == 1.0
    assert mcnemar_exact(3, 3) == 1.0
    assert mcnemar_exact(1, 0) == 1.0
    assert mcnemar_exact(6, 0) == pytest.approx(2 / 64)


@pytest.mark.parametrize(("b", "c"), [(0, 5), (4, 1), (9, 3), (14, 2), (20, 11), (30, 0)])
def test_mcnemar_exact_matches_scipy_and_is_symmetric(b: int, c: int) -> None:
    p = mcnemar_exact(b, c)
    assert p == pytest.approx(binomtest(b, b + c, 0.5).pvalue, rel=1e-9)
    assert p == mcnemar_exact(c, b)


def test_mcnemar_exact_errors() -> None:
    with pytest.raises(InvalidValueError, match="b must be a non-negative int; got -2"):
        mcnemar_exact(-2, 1)
    with pytest.raises(InvalidValueError, match="c must be a non-negative int; got 1.5"):
        mcnemar_exact(1, 1.5)  # type: ignore[arg-type]


# ---------------------------------------------------------------------- real inputs
def _row(recs: list[TrialRecord]) -> dict[str, Any]:
    k = sum(r.success for r in recs)
    failures: dict[str, int] = {}
    for r in recs:
        if not r.success:
            failures[r.outcome] = failures.get(r.outcome, 0) + 1
    lo, hi = wilson_interval(k, len(recs))
    return {
        "trials": len(recs),
        "success": k,
        "success_rate": k / len(recs),
        "ci95": [lo, hi],
        "failures": failures,
    }


def _paired_counts(a: list[TrialRecord], b: list[TrialRecord]) -> dict[str, Any]:
    by_seed = {r.seed: r for r in a}
    bb = sum(1 for r in b if r.success and not by_seed[r.seed].success)
    cc = sum(1 for r in b if not r.success and by_seed[r.seed].success)
    return {"b": bb, "c": cc, "p": mcnemar_exact(bb, cc)}


class Inputs:
    """Real trials of the paper's scenario: open loop, a classifier, closed loop."""

    def __init__(self) -> None:
        spec = TrialSpec.from_scenario()
        self.scenario: Scenario = spec.scenario
        self.dataset_records = [run_campaign_trial(spec, i) for i in range(12)]
        self.dataset = SnapshotDataset.from_records(self.dataset_records)
        if not (0 < int(np.sum(self.dataset.labels == "peel")) < self.dataset.n_trials):
            pytest.fail("the 12 open-loop trials of the paper's scenario need both outcomes")
        self.classifier = MediumClassifier().fit_dataset(self.dataset)
        env = CuttingEnv(self.scenario)
        dmp = CartesianDMP.from_dict(spec.dmp_dict)
        ctrl = UncertaintyFeedback(
            self.classifier, TwoPhaseSchedule.paper(-env.nominal_fruit.radial)
        )
        self.closed = [
            run_trial(env, dmp, ctrl, seed=trial_seed(0, i), controller_name="paper")
            for i in range(4)
        ]
        self.nominal = self.dataset_records[:4]
        self.records = {
            "nominal": self.nominal,
            "dataset": self.dataset_records,
            "closed_loop": self.closed,
            "paired_open": self.dataset_records[:4],
            "paired_closed": self.closed,
        }
        self.results: dict[str, Any] = {
            "edgecut_version": "0.1.0-test",
            "seed": 0,
            "config": self.scenario.to_dict(),
            "config_hash": self.scenario.config_hash(),
            "wall_s": 42.0,
            "stages_s": {"nominal": 2.0, "dataset": 6.0, "closed_loop": 2.5},
            "nominal": _row(self.nominal),
            "dataset": _row(self.dataset_records),
            "open_loop": _row(self.dataset_records),
            "closed_loop": _row(self.closed),
            "classifier": {
                "validation": {"tp": 120, "fn": 40, "fp": 50, "tn": 100},
                "test": {"tp": 30, "fn": 10, "fp": 12, "tn": 40, "roc_auc": 0.81},
                "test_truth": {"tp": 20, "fn": 5, "fp": 30, "tn": 37, "auc": 0.7, "ece": 0.1},
                "C": 1.0,
                "feature_map": "paper",
            },
            "paired": {
                "n": 4,
                "rows": {"open_loop": _row(self.dataset_records[:4]), "paper": _row(self.closed)},
                "mcnemar": {
                    "paper_vs_open_loop": _paired_counts(self.dataset_records[:4], self.closed)
                },
            },
        }


@pytest.fixture(scope="module")
def inputs() -> Inputs:
    return Inputs()


@pytest.fixture(scope="module")
def report(inputs: Inputs, tmp_path_factory: pytest.TempPathFactory) -> tuple[ReportFiles, float]:
    out = tmp_path_factory.mktemp("report")
    t0 = time.perf_counter()
    files = write_report(
        inputs.results,
        inputs.records,
        out,
        classifier=inputs.classifier,
        dataset=inputs.dataset,
        scenario=inputs.scenario,
        render=True,
    )
    return files, time.perf_counter() - t0


# ---------------------------------------------------------------------- tables
PAPER_STRINGS = (
    "673", "431", "306", "750", "174", "66", "65", "199",
    "0.61", "0.71", "34 %", "0.73", "0.75", "26 %", "72 %", "50 %",
)  # fmt: skip


def test_tables_markdown_paper_layout_and_numbers(inputs: Inputs) -> None:
    md = tables_markdown(inputs.results)
    assert "Table I. Logistic regression model evaluation (simulation)" in md
    assert "Table I. Logistic regression model evaluation (paper, real PR2)" in md
    assert "Table II. Method comparison" in md
    assert (
        "| | Validation: Predicted Peel | Validation: Predicted Pulp | Test: Predicted Peel "
        "| Test: Predicted Pulp |" in md
    )
    assert "| Actual Peel | 120 | 40 | 30 | 10 |" in md
    assert "| Actual Pulp | 50 | 100 | 12 | 40 |" in md
    assert "| Actual Peel | 673 | 431 | 174 | 66 |" in md
    assert "| Sensitivity | 0.61 | | 0.73 | |" in md
    assert "| Misclas. rate | 34 % | | 26 % | |" in md
    for s in PAPER_STRINGS:
        assert s in md, s
    # Table II in the paper's rows and columns, the paper's beside.
    assert (
        "| Control scheme | Open-loop | Closed-loop | Open-loop (paper) | Closed-loop (paper) |"
        in md
    )
    ol, cl = inputs.results["open_loop"], inputs.results["closed_loop"]
    assert f"| Successful trials | {ol['success']} | {cl['success']} | 55 | 36 |" in md
    fail_ol, fail_cl = ol["trials"] - ol["success"], cl["trials"] - cl["success"]
    assert f"| Failed trials | {fail_ol} | {fail_cl} | 56 | 14 |" in md
    rate = f"{100 * ol['success'] / ol['trials']:.0f} %"
    assert re.search(rf"\| Success rate \| {rate} \| \d+ % \| 50 % \| 72 % \|", md)
    lo, hi = wilson_interval(36, 50)
    assert f"{100 * lo:.0f}–{100 * hi:.0f} %" in md  # the paper's own interval
    assert "Failures: stuck in peel" in md and "Failures: segment torn" in md
    # The paired table and McNemar.
    m = inputs.results["paired"]["mcnemar"]["paper_vs_open_loop"]
    assert "Table II, paired" in md
    assert f"| Discordant pairs b / c | — | {m['b']} / {m['c']} |" in md
    assert "McNemar exact p vs open loop" in md
    # The nominal DMP against the paper's 2 of 10.
    assert "| Successful trials | " in md and "| 2 |" in md
    assert "Evaluation of the nominal DMP" in md
    # Threshold-free extras: "auc" and "roc_auc" both read.
    assert "0.810" in md and "0.700" in md


def test_tables_tolerate_missing_keys() -> None:
    md = tables_markdown({})
    assert "Table I" in md and "Table II" in md and "n/a" in md
    for s in PAPER_STRINGS:
        assert s in md, s
    assert "Table II, paired" not in md
    partial = {"closed_loop": {"trials": 50, "success": 40}, "classifier": {"test": {"tp": 1}}}
    md = tables_markdown(partial)
    assert "| Successful trials | n/a | 40 | 55 | 36 |" in md
    with pytest.raises(InvalidValueError, match="results must be a dict; got list"):
        tables_markdown([])  # type: ignore[arg-type]


def test_extra_controller_rows_are_generic() -> None:
    row = {"trials": 20, "success": 10, "failures": {"stuck_in_peel": 9, "knife_slipped": 1}}
    results = {
        "paired": {
            "n": 20,
            "rows": {
                "paper": {"trials": 20, "success": 14, "failures": {"stuck_in_peel": 6}},
                "open_loop": row,
                "improved": {"trials": 20, "success": 18, "failures": {"segment_torn": 2}},
            },
            "mcnemar": {
                "paper_vs_open_loop": {"b": 5, "c": 1, "p": 0.21875},
                "improved_vs_open_loop": {"b": 9, "c": 1},
                "improved_vs_paper": {"b": 4, "c": 0, "p": 0.125},
            },
        }
    }
    md = tables_markdown(results)
    # Open loop first, then the other rows in their order.
    assert "| Control scheme | Open-loop | Closed-loop | Closed-loop (improved) |" in md
    assert "| Successful trials | 10 | 14 | 18 |" in md
    assert "| Discordant pairs b / c | — | 5 / 1 | 9 / 1 |" in md
    p = f"{mcnemar_exact(9, 1):.3f}"  # computed where the results lack it
    assert f"| McNemar exact p vs open loop | — | 0.219 | {p} |" in md
    assert "Failures: knife slipped" in md
    assert "| improved vs paper | 4 | 0 | 0.125 |" in md


def test_print_tables_with_rich(inputs: Inputs) -> None:
    console = Console(record=True, width=160, file=io.StringIO())
    print_tables(inputs.results, console)
    text = console.export_text()
    assert "Table I. Logistic regression model evaluation (simulation)" in text
    assert "Table II. Method comparison" in text
    assert "Closed-loop (paper)" in text and "673" in text and "Wilson 95 % interval" in text


# ---------------------------------------------------------------------- figures
def test_edge_of_poses_matches_pose_and_the_simulator(inputs: Inputs) -> None:
    rec = inputs.closed[0]
    knife = CuttingEnv().knife
    expected = np.array(
        [Pose.from_array(p).position + Pose.from_array(p).matrix @ knife.edge_mid_in_tool
         for p in rec.commanded]
    )  # fmt: skip
    np.testing.assert_allclose(edge_of_poses(rec.commanded, knife), expected, atol=1e-12)
    # The measured tool pose puts the edge where the simulator's ground truth has it
    # (to the effort-noise-free kinematics: well under a millimetre).
    edge = edge_of_poses(rec.tool, knife)
    np.testing.assert_allclose(edge[0], rec.truth["edge"][0], atol=1e-9)
    assert float(np.max(np.linalg.norm(edge - rec.truth["edge"], axis=1))) < 1e-3
    with pytest.raises(InvalidValueError, match=r"poses must have shape \(N, 7\); got shape"):
        edge_of_poses(np.zeros((3, 6)))


def _fruit_of(inputs: Inputs, rec: TrialRecord) -> Fruit:
    env = CuttingEnv(inputs.scenario)
    env.reset(seed=rec.seed)
    assert env.fruit is not None
    return env.fruit


def test_plot_paths_draws_the_true_boundary_and_the_paths(inputs: Inputs) -> None:
    rec = max(inputs.closed, key=lambda r: float(np.abs(r.offset).max()))
    fruit = _fruit_of(inputs, rec)
    fig = plot_paths(rec, fruit)
    assert isinstance(fig, Figure)
    assert len(fig.axes) == 4  # section, belief, its twin, depth
    section = fig.axes[0]
    lines = {ln.get_label(): ln for ln in section.lines}
    boundary = lines["true pulp/peel boundary"]
    x, z = np.asarray(boundary.get_xdata()), np.asarray(boundary.get_ydata())
    r = np.hypot(x, z)
    dirs = (np.outer(x, fruit.radial) + np.outer(z, [0.0, 0.0, 1.0])) / r[:, None]
    np.testing.assert_allclose(r, 1e3 * fruit.boundary_radius(dirs), rtol=1e-9)
    skin = lines["outer skin"]
    np.testing.assert_allclose(
        np.hypot(skin.get_xdata(), skin.get_ydata()), 1e3 * fruit.radius, rtol=1e-12
    )
    # The executed path is the simulator's edge, in mid-plane coordinates.
    coll = [c for c in section.collections if isinstance(c, LineCollection)][0]
    start = coll.get_segments()[0][0]
    rel = rec.truth["edge"][0] - fruit.center
    np.testing.assert_allclose(start, 1e3 * np.array([rel @ fruit.radial, rel[2]]), atol=1e-9)
    nominal = np.asarray(lines["nominal path (DMP)"].get_xydata())
    commanded = np.asarray(lines["commanded path"].get_xydata())
    assert np.max(np.abs(nominal - commanded)) > 1.0  # the correction moved it (mm)
    fig.savefig(Path("/dev/null"), format="png", dpi=40)


def test_plot_success_rates() -> None:
    fig = plot_success_rates(
        {"open loop": (55, 111), "closed loop": (36, 50)}, {"open loop": (1, 2)}
    )
    ax = fig.axes[0]
    assert len(ax.patches) == 2
    assert [t.get_text() for t in ax.get_yticklabels()] == ["open loop", "closed loop"]
    with pytest.raises(InvalidValueError, match="rows must hold at least one group"):
        plot_success_rates({})


# ---------------------------------------------------------------------- the report
def test_write_report_writes_every_file(report: tuple[ReportFiles, float]) -> None:
    files, seconds = report
    print(f"write_report with rendering took {seconds:.1f} s")
    assert files.html.is_file() and files.tables_md.is_file()
    expected = {"summary_statistics", "classified_trace", "paths", "success_rates", "reliability"}
    assert set(files.figures) == expected
    for png, svg in files.figures.values():
        assert png.parent.name == "figures" and png.suffix == ".png"
        assert png.read_bytes()[:8] == PNG
        assert svg.suffix == ".svg" and b"<svg" in svg.read_bytes()[:2000]
    if files.still is None:
        assert any("rendering unavailable" in n for n in files.notes), files.notes
        pytest.skip(f"no offscreen OpenGL here: {files.notes}")
    assert files.still.read_bytes()[:8] == PNG
    assert files.gif is not None and files.gif.read_bytes()[:6] in (b"GIF87a", b"GIF89a")
    assert not files.notes, files.notes


def test_the_report_drawn_on_two_processes_is_the_same_files(
    inputs: Inputs, report: tuple[ReportFiles, float], tmp_path: Path
) -> None:
    files, _ = report
    again = write_report(
        inputs.results,
        inputs.records,
        tmp_path / "two",
        classifier=inputs.classifier,
        dataset=inputs.dataset,
        scenario=inputs.scenario,
        render=True,
        workers=2,
    )
    assert again.notes == files.notes
    for name, (png, svg) in files.figures.items():
        assert again.figures[name][0].read_bytes() == png.read_bytes(), name
        assert again.figures[name][1].read_bytes() == svg.read_bytes(), name
    if files.gif is not None:
        assert again.gif is not None and again.still is not None and files.still is not None
        assert again.gif.read_bytes() == files.gif.read_bytes()
        assert again.still.read_bytes() == files.still.read_bytes()


def test_report_html_is_self_contained(report: tuple[ReportFiles, float]) -> None:
    files, _ = report
    text = files.html.read_text(encoding="utf-8")
    assert text.startswith("<!DOCTYPE html>")
    assert "http://" not in text and "https://" not in text
    assert "file:" not in text
    srcs = re.findall(r'src="([^"]{0,40})', text)
    assert srcs and all(s.startswith("data:image/") for s in srcs), srcs
    assert not re.search(r"<(link|script|iframe)\b", text)
    assert not re.search(r"url\(", text)
    n_png = text.count('src="data:image/png;base64,')
    assert n_png >= len(files.figures)
    if files.gif is not None:
        assert 'src="data:image/gif;base64,' in text


def test_report_html_reads_like_the_results_section(
    inputs: Inputs, report: tuple[ReportFiles, float]
) -> None:
    files, _ = report
    text = files.html.read_text(encoding="utf-8")
    for s in (
        "simulation reproduction",
        "Scenario <b>paper</b>",
        "World: PR2 right arm, paring knife, half grapefruit",  # the scenario's description
        "seed 0",
        "edgecut 0.1.0-test",
        "wall time 42.0 s",
        "Evaluation of the nominal DMP",
        "Table I. Logistic regression model evaluation (simulation)",
        "Table I. Logistic regression model evaluation (paper, real PR2)",
        "Table II. Method comparison",
        "Table II, paired",
        "McNemar exact p vs open loop",
        "Wilson 95 % interval",
        "Online DMP adaptation",
        "Figure 1.",
        "Fig. 4",
        "Fig. 5",
    ):
        assert s in text, s
    for s in PAPER_STRINGS:
        assert s in text, s
    assert "The paper: 2 of 10" in text
    assert text.count('colspan="2"') >= 2 * 2 * 3  # the spanning rate cells of both Table Is
    md = files.tables_md.read_text(encoding="utf-8")
    assert md == tables_markdown(inputs.results)


def test_write_report_with_results_only(tmp_path: Path) -> None:
    results = {
        "closed_loop": {"trials": 50, "success": 36},
        "open_loop": {"trials": 111, "success": 55},
    }
    files = write_report(results, {}, tmp_path / "r", render=True)
    assert set(files.figures) == {"success_rates"}
    assert files.still is None and files.gif is None
    text = files.html.read_text(encoding="utf-8")
    for what in ("summary statistics (Fig. 4)", "classified trace (Fig. 5)", "paths against"):
        assert any(n.startswith(what) for n in files.notes), (what, files.notes)
        assert what in text
    assert "summary statistics (Fig. 4) left out: no dataset given." in text
    assert "Table II. Method comparison" in text
    with pytest.raises(InvalidValueError, match="records must be a dict of lists"):
        write_report(results, [], tmp_path / "bad")  # type: ignore[arg-type]


def test_the_report_shows_the_ensemble_of_its_folder(tmp_path: Path) -> None:
    import json
    import shutil

    from edgecut.report.ensemble import ENSEMBLE_FILE, ensemble_markdown, load_ensemble

    results = {"closed_loop": {"trials": 50, "success": 36}}
    out = tmp_path / "r"
    out.mkdir()
    source = Path(__file__).resolve().parents[1] / "docs" / "control" / "ensemble-robust.json"
    shutil.copy(source, out / ENSEMBLE_FILE)
    rows = load_ensemble(source)
    files = write_report(results, {}, out, render=False)
    assert "ensemble" in files.figures
    text = files.html.read_text(encoding="utf-8")
    assert "Across the posterior ensemble" in text
    for r in rows:  # every world with its successes and Wilson interval
        assert f">{r['world']}<" in text or f">{r['world']} (in-sample)<" in text
    # robust was tuned on the posterior worlds: their rows say so, the others do not.
    assert ">world-01 (in-sample)<" in text and ">harder_noisy<" in text
    assert "262 (83-91 %)" in text and "118 / 2, 1.1e-32" in text
    md = files.tables_md.read_text(encoding="utf-8")
    assert "## Across the posterior ensemble" in md and "world-08" in md
    assert ensemble_markdown(rows).splitlines()[2].startswith("| paper | 147 (43-55 %)")
    # Rows written before the bound kept each controller's savable successes have no share.
    assert "— (no split: an earlier bound)" in ensemble_markdown(rows)
    # A broken file leaves the ensemble out, says so, and loses nothing else.
    bad = json.loads(source.read_text())
    del bad[3]["bound"]
    (out / ENSEMBLE_FILE).write_text(json.dumps(bad))
    with pytest.warns(RuntimeWarning, match=r"ensemble.json.*row 3: 'bound'"):
        again = write_report(results, {}, out, render=False)
    assert "ensemble" not in again.figures and "success_rates" in again.figures
    with pytest.raises(InvalidValueError, match=r"ensemble file .*x\.json.*readable JSON"):
        load_ensemble(tmp_path / "x.json")


def test_write_report_rebuilds_the_scenario_from_the_results(
    inputs: Inputs, tmp_path: Path
) -> None:
    # No scenario argument: the fruit comes from results["config"]; no rendering.
    files = write_report(
        inputs.results, {"closed_loop": inputs.closed}, tmp_path / "r", render=False
    )
    assert "paths" in files.figures
    assert "summary_statistics" not in files.figures  # no dataset records, no dataset
    assert files.still is None and "rendering not requested" in files.notes
    assert PAPER["closed_loop"]["success"] == 36


# ---------------------------------------------------------------------- every stage's rate
def test_the_success_rate_figure_shows_every_stage(tmp_path: Path) -> None:
    from matplotlib.container import ErrorbarContainer

    from edgecut.report.figures import success_rate_rows
    from edgecut.stats import wilson_interval

    results = {
        "nominal": {"trials": 10, "success": 3},
        "open_loop": {"trials": 111, "success": 52},
        "closed_loop": {"trials": 50, "success": 38},
        "improved": {"controller": "paper-contact-radial", "trials": 50, "success": 44},
        "paired": {
            "n": 40,
            "rows": {
                "open_loop": {"trials": 40, "success": 18},
                "paper": {"trials": 40, "success": 29},
                "paper-contact-radial": {"trials": 40, "success": 35},
            },
        },
    }
    rows, paper = success_rate_rows(results)
    assert list(rows) == [
        "nominal DMP",
        "dataset (open loop)",
        "closed loop (paper)",
        "closed loop (paper-contact-radial)",
        "paired: open-loop",
        "paired: closed-loop",
        "paired: paper-contact-radial",
    ]
    assert rows["closed loop (paper-contact-radial)"] == (44, 50)
    assert paper == {
        "nominal DMP": (2, 10),
        "dataset (open loop)": (55, 111),
        "closed loop (paper)": (36, 50),
        "paired: open-loop": (55, 111),
        "paired: closed-loop": (36, 50),
    }
    fig = plot_success_rates(rows, paper)
    ax = fig.axes[0]
    assert [t.get_text() for t in ax.get_yticklabels()] == list(rows)
    assert len(ax.patches) == len(rows)
    for bar, (k, n) in zip(ax.patches, rows.values(), strict=True):
        assert bar.get_width() == pytest.approx(k / n)  # type: ignore[attr-defined]
    # One Wilson 95 % error bar per row (black) and per row the paper has (red).
    bars = [c for c in ax.containers if isinstance(c, ErrorbarContainer)]
    assert len(bars) == len(rows) + len(paper)
    (_, _, (segments,)) = bars[-1]  # the last row: the improved controller paired, 35 of 40
    (lo, hi) = segments.get_segments()[0][:, 0]
    assert (lo, hi) == pytest.approx(wilson_interval(35, 40))
    # The improved row, from its records when results.json lacks it.
    only_records = {"closed_loop": results["closed_loop"]}
    recs = {"improved": [_outcome_record("success"), _outcome_record("stuck_in_peel")]}
    rows2, _ = success_rate_rows(only_records, recs)
    assert rows2 == {"closed loop (paper)": (38, 50), "closed loop (improved)": (1, 2)}
    # The report draws it: the caption names every stage.
    files = write_report(results, {}, tmp_path / "r", render=False)
    assert "success_rates" in files.figures
    assert "the improved controller" in files.html.read_text(encoding="utf-8")


def _outcome_record(outcome: str) -> TrialRecord:
    z = np.zeros((1, 7))
    return TrialRecord(
        seed=0, mode="paper", controller="x", t=np.zeros(1), q=z, dq=z, effort=z, q_target=z,
        nominal=z, commanded=z, tool=z, offset=np.zeros((1, 3)), belief=np.zeros(1),
        snapshot_ticks=np.full(24, -1), snapshots=np.full((24, 7), np.nan), outcome=outcome,
        outcome_time=0.0, reason="", label="pulp",
    )  # fmt: skip


def test_a_row_is_in_sample_by_its_worlds_physics_not_its_file_name() -> None:
    from edgecut.config import config_dir, load_scenario
    from edgecut.protocol.ensemble import world_hash
    from edgecut.report.ensemble import world_label

    root = config_dir()

    def row(path: Path | None, world: str = "world-03") -> dict[str, object]:
        h = None if path is None else world_hash(load_scenario(path).to_dict())
        return {"world": world, "improved_name": "robust", "world_hash": h}

    tuned = root / "calibrated/world-03.toml"
    other = root / "paper-consistent/world-03.toml"
    assert world_label(row(tuned)) == "world-03 (in-sample)"
    assert world_label(row(tuned, "renamed")) == "renamed (in-sample)"
    assert world_label(row(other)) == "world-03"  # another calibration's world-03
    from edgecut.config import with_segments_per_fruit

    k4 = with_segments_per_fruit(load_scenario(tuned), 4).to_dict()  # cut 4 to a fruit
    assert world_label({"world": "w", "improved_name": "robust", "world_hash": world_hash(k4)}) == (
        "w (in-sample)"
    )
    # Rows written before they carried the hash: by the tuning's file names.
    assert world_label(row(None)) == "world-03 (in-sample)"
    assert world_label(row(None, "harder_noisy")) == "harder_noisy"
    assert world_label({**row(tuned), "improved_name": "memory"}) == "world-03"
    assert world_hash({"not": "a scenario"}) is None and world_hash(None) is None
