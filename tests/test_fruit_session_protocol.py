"""Fruit sessions through the protocol, the ablation's table, the report and the CLI."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from typer.testing import CliRunner

from edgecut.cli import app
from edgecut.config import Scenario, with_segments_per_fruit
from edgecut.exceptions import InvalidValueError
from edgecut.protocol import ProtocolSizes, reproduce
from edgecut.protocol.ablation import ablation_markdown
from edgecut.protocol.summary import clustered_rate, clustered_records, segment_rates
from edgecut.report import tables_markdown
from edgecut.store import TrialStore

# The paper's stages keep their trial counts at K = 2: 16 dataset trials are 8 fruits.
TINY = ProtocolSizes(nominal=2, dataset=16, n_test=4, n_folds=2, closed_loop=2)


@pytest.fixture(scope="module")
def session_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict]:
    out = tmp_path_factory.mktemp("k2") / "out"
    sc = with_segments_per_fruit(Scenario.default(), 2)
    result = reproduce(sc, out=out, sizes=TINY, paired=3, progress=False)
    return out, result.results


def test_reproduce_keeps_the_stages_trials_and_reports_the_clustered_test(
    session_run: tuple[Path, dict],
) -> None:
    out, results = session_run
    assert results["segments_per_fruit"] == 2 and results["sizes"]["dataset"] == 16
    paired = results["paired"]
    assert (paired["n"], paired["fruits"], paired["segments_per_fruit"]) == (6, 3, 2)
    assert set(paired["clustered"]) == set(paired["mcnemar"])
    for key, c in paired["clustered"].items():
        assert (c["b"], c["c"]) == (paired["mcnemar"][key]["b"], paired["mcnemar"][key]["c"])
        assert c["clusters"] == 3 and 0.0 <= c["p"] <= 1.0
        lo, hi = c["difference_ci"]
        assert lo <= c["difference"] <= hi
    assert paired["success_bound"]["fruits"] == 6  # the bound per segment
    # Every stage's trials were cut K to a fruit, each stored with its fruit and segment;
    # the paired stage's 3 fruits are 6 trials.
    for stage, n in (("nominal", 2), ("dataset", 16), ("closed_loop", 2), ("paired_open", 6)):
        recs = [TrialStore(out / "store" / stage).read(i) for i in range(n)]
        assert [(r.fruit_index, r.segment_index) for r in recs] == [
            (i // 2, i % 2) for i in range(n)
        ]
    text = tables_markdown(json.loads((out / "results.json").read_text()))
    assert "Paired comparisons on shared fruits (clustered over fruits)" in text
    assert "The trials share fruits: 3 fruits, 2 segments each" in text
    assert "Durkalski" in text
    # Each controller's success by the segment's place in its fruit: 3 trials per index.
    for name, by in paired["by_segment"].items():
        assert [(r["segment"], r["trials"]) for r in by] == [(0, 3), (1, 3)], name
        wins = sum(r["success"] for r in by)
        assert wins == paired["rows"][name]["success"]
        assert all(r["ci95"][0] <= r["success"] / 3 <= r["ci95"][1] for r in by)
    assert "Success by the segment's place in its fruit" in text and "segment 2" in text


def test_one_segment_per_fruit_writes_no_clustered_table() -> None:
    results = {"paired": {"n": 4, "rows": {}, "mcnemar": {}}}
    assert "clustered" not in tables_markdown(results)


def test_rates_by_segment_need_fruit_sessions(session_run: tuple[Path, dict]) -> None:
    out, _ = session_run
    one = [TrialStore(out / "store" / "paired_open").read(0)]
    one[0].segment_index = None
    with pytest.raises(InvalidValueError, match="rates by segment need fruit-session trials"):
        segment_rates(one)


def test_clustered_records_need_fruit_sessions(session_run: tuple[Path, dict]) -> None:
    out, _ = session_run
    a = [TrialStore(out / "store" / "paired_open").read(i) for i in range(6)]
    b = [TrialStore(out / "store" / "paired_paper").read(i) for i in range(6)]
    assert clustered_records(a, b)["clusters"] == 3
    assert clustered_rate(a)["fruits"] == 3
    one = [TrialStore(out / "store" / "paired_open").read(0)]
    one[0].fruit_index = None  # as a fresh fruit's record has
    with pytest.raises(InvalidValueError, match="need fruit-session trials"):
        clustered_records(one, b[:1])
    with pytest.raises(InvalidValueError, match="a clustered rate needs fruit-session trials"):
        clustered_rate(one)
    with pytest.raises(InvalidValueError, match="not of the same fruits, position by position"):
        clustered_records(a[:2], b[2:4])


def test_ablation_markdown_adds_the_clustered_lines() -> None:
    row = {
        "success": 3, "trials": 4, "success_rate": 0.75, "ci95": [0.3, 0.95],
        "failures": {"stuck_in_peel": 1, "segment_torn": 0, "aborted": 0},
        "vs_open_loop": {"b": 2, "c": 0, "p": 0.5}, "vs_paper": None,
        "vs_open_loop_clustered": {"p": 0.16, "difference": 0.5, "difference_ci": [0.0, 1.0]},
        "vs_paper_clustered": None,
    }  # fmt: skip
    table = {
        "scenario": "paper",
        "seed": 0,
        "trials": 2,
        "segments_per_fruit": 2,
        "rows": {"x": row},
    }
    text = ablation_markdown(table)
    assert "2 paired fruits, 2 segments each." in text
    assert "| x | p = 0.16, +50.0 (+0.0 to +100.0) pts | — |" in text
    del table["segments_per_fruit"]
    assert "Durkalski" not in ablation_markdown(table)


def test_collect_cuts_k_segments_of_each_fruit(tmp_path: Path) -> None:
    out = tmp_path / "s"
    args = ["collect", "--trials", "2", "--segments-per-fruit", "2", "--out", str(out)]
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 0, result.output
    store = TrialStore(out)
    assert store.indices() == [0, 1, 2, 3]
    assert [store.read(i).segment_index for i in range(4)] == [0, 1, 0, 1]
    assert [store.read(i).fruit_index for i in range(4)] == [0, 0, 1, 1]


def test_ablation_of_remembering_controllers_with_the_bound_and_a_reference_row(
    tmp_path: Path,
) -> None:
    from edgecut.protocol import run_ablation

    sc = with_segments_per_fruit(Scenario.default(), 2)
    res = run_ablation(
        sc, out=tmp_path / "abl", trials=2, controllers=["paper", "robust", "memory", "roboninja"],
        sizes=TINY, workers=1, bound=True, versus="robust",
    )  # fmt: skip
    table = res.table
    assert table["versus"] == "robust" and table["segments_per_fruit"] == 2
    rows = table["rows"]
    assert rows["robust"]["vs_robust"] is None and rows["open_loop"]["vs_robust"] is None
    for name in ("memory", "roboninja", "paper"):
        assert {"b", "c", "p"} <= set(rows[name]["vs_robust"])
        assert rows[name]["vs_robust_clustered"]["clusters"] == 2
        assert [r["segment"] for r in rows[name]["by_segment"]] == [0, 1]
    # The memory of each segment is stored with its trial; the memoryless rows store none.
    memory = [TrialStore(tmp_path / "abl" / "store" / "memory").read(i) for i in range(4)]
    assert [r.memory is not None for r in memory] == [True] * 4
    assert TrialStore(tmp_path / "abl" / "store" / "robust").read(1).memory is None
    bound = table["success_bound"]
    assert bound["fruits"] == 4 and 0 <= bound["bound"] <= 4
    later = bound["later_shares"]
    for name, s in bound["shares"].items():
        assert s["savable"] + s["beyond"] == rows[name]["success"]
        assert later[name]["segments"] == 2 and later[name]["bound"] <= 2
    text = res.markdown
    assert "Against `robust` on the same segments:" in text
    assert "| controller | of the bound | segments 2-2 (bound" in text
    assert (tmp_path / "abl" / "ablation.md").read_text().strip() == text
