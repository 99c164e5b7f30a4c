"""``edgecut ablation`` and ``edgecut ensemble``, and the library functions behind them.

Each command runs once (module fixtures) on the smallest protocol that trains a classifier,
with ``--quick``'s sizes replaced by those, on one or two paired fruits.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from typer.testing import CliRunner

import edgecut.protocol
from edgecut.cli import app
from edgecut.exceptions import InvalidValueError, UnknownNameError
from edgecut.protocol import (
    ProtocolSizes,
    ablation_markdown,
    ensemble_row,
    mcnemar_paired,
    outcome_summary,
    run_ablation,
    run_ensemble,
    stage_seed,
)

RUNNER = CliRunner()
TINY = ProtocolSizes(nominal=1, dataset=12, n_test=3, n_folds=3, closed_loop=1)
ROW_KEYS = {
    "world", "n", "open_loop", "paper", "improved_name", "improved", "paper_vs_open",
    "improved_vs_paper", "torn", "early_paper", "bound", "table1_test", "dataset", "seconds",
    "world_hash",
}  # fmt: skip


@pytest.fixture(scope="module")
def tiny_quick() -> pytest.MonkeyPatch:
    """``--quick`` runs the protocol at :data:`TINY` (the commands read QUICK_SIZES late)."""
    patch = pytest.MonkeyPatch()
    patch.setattr(edgecut.protocol, "QUICK_SIZES", TINY)
    yield patch
    patch.undo()


@pytest.fixture(scope="module")
def ablation_run(tmp_path_factory: pytest.TempPathFactory, tiny_quick: object) -> Path:
    out = tmp_path_factory.mktemp("ablation") / "out"
    args = ["ablation", "--quick", "--trials", "2", "--controllers", "paper,robust"]
    result = RUNNER.invoke(app, [*args, "--residual", "--workers", "1", "--out", str(out)])
    assert result.exit_code == 0, result.output
    (out / "stdout.txt").write_text(result.stdout)
    return out


def test_ablation_writes_one_row_per_controller_on_the_same_fruits(ablation_run: Path) -> None:
    from edgecut.campaign import trial_seed
    from edgecut.config import Scenario
    from edgecut.store import TrialStore

    table = json.loads((ablation_run / "ablation.json").read_text())
    scenario = Scenario.default()
    assert list(table) == [
        "scenario",
        "seed",
        "trials",
        "classifier_test_misclassification",
        "blas",
        "rows",
    ]
    assert table["blas"] and all(b["library"] and "kernel" in b for b in table["blas"])
    assert (table["scenario"], table["seed"], table["trials"]) == (scenario.name, scenario.seed, 2)
    assert list(table["rows"]) == ["open_loop", "paper", "robust", "servo+residual"]
    results = json.loads((ablation_run / "protocol" / "results.json").read_text())
    test = results["classifier"]["test"]["misclassification"]
    assert table["classifier_test_misclassification"] == test
    assert "improved" not in results and "paired" not in results  # the protocol alone
    records = {n: list(TrialStore(ablation_run / "store" / n).records()) for n in table["rows"]}
    seeds = [trial_seed(stage_seed(scenario.seed, "paired"), i) for i in range(2)]
    for name, row in table["rows"].items():
        recs = records[name]
        assert [r.seed for r in recs] == seeds, name  # the paired stage's fruits, every row
        summary = json.loads(json.dumps(outcome_summary(recs)))
        assert {k: row[k] for k in summary} == summary
        opened = records["open_loop"]
        assert row["vs_open_loop"] == (
            None if name == "open_loop" else mcnemar_paired(opened, recs)
        )
        paper = mcnemar_paired(records["paper"], recs)
        assert row["vs_paper"] == (None if name in ("open_loop", "paper") else paper)
    assert [r.controller for r in records["servo+residual"]] == ["servo+residual"] * 2


def test_ablation_prints_and_writes_the_markdown_of_its_table(ablation_run: Path) -> None:
    table = json.loads((ablation_run / "ablation.json").read_text())
    md = (ablation_run / "ablation.md").read_text()
    assert md == ablation_markdown(table) + "\n"
    assert md.splitlines()[0] == f"Scenario `{table['scenario']}`, seed 0, 2 paired fruits."
    rows = [line for line in md.splitlines() if line.startswith("| ") and "---" not in line]
    assert [r.split(" | ")[0] for r in rows[1:]] == [
        "| open_loop", "| paper", "| robust", "| servo+residual",
    ]  # fmt: skip
    assert rows[1].endswith("| — | — |") and rows[2].endswith(" | — |")
    assert md.rstrip("\n") in (ablation_run / "stdout.txt").read_text()


def test_ablation_resumes_to_the_same_table_and_refuses_its_out_without_resume(
    ablation_run: Path,
) -> None:
    before = (ablation_run / "ablation.json").read_bytes()
    args = ["ablation", "--quick", "--trials", "2", "--controllers", "paper,robust", "--residual"]
    result = RUNNER.invoke(app, [*args, "--workers", "1", "--out", str(ablation_run), "--resume"])
    assert result.exit_code == 0, result.output
    assert (ablation_run / "ablation.json").read_bytes() == before
    result = RUNNER.invoke(app, [*args, "--out", str(ablation_run)])
    assert result.exit_code == 2
    assert "already holds the trials of an ablation (in protocol/store/" in result.stderr
    assert "--resume" in result.stderr


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"trials": 0}, InvalidValueError, "trials must be an int >= 1; got 0"),
        ({"trials": True}, InvalidValueError, "trials must be an int >= 1"),
        ({"controllers": []}, InvalidValueError, "at least one controller"),
        ({"controllers": ["paper", "paper"]}, InvalidValueError, "lists 'paper' 2 times"),
        ({"controllers": ["paper", "sevro"]}, UnknownNameError, "sevro"),
        (
            {"controllers": ["paper"], "versus": "robust"},
            InvalidValueError,
            "versus must be one of the controllers \\(paper\\); got 'robust'",
        ),
    ],
)
def test_ablation_refuses_bad_arguments_before_any_work(
    tmp_path: Path, kwargs: dict, error: type[Exception], match: str
) -> None:
    with pytest.raises(error, match=match):
        run_ablation(out=tmp_path / "out", sizes=TINY, **kwargs)
    assert not (tmp_path / "out").exists()


@pytest.fixture(scope="module")
def ensemble_run(tmp_path_factory: pytest.TempPathFactory, tiny_quick: object) -> Path:
    root = tmp_path_factory.mktemp("ensemble")
    (root / "world-a.toml").write_text('extends = "paper.toml"\n')
    (root / "world-b.toml").write_text('extends = "paper.toml"\nseed = 3\n')
    args = ["ensemble", str(root / "world-a.toml"), str(root / "world-b.toml"), "--quick"]
    args += ["--paired", "1", "--controller", "paper-contact", "--workers", "1"]
    args += ["--out", str(root / "out"), "--json", str(root / "t.json")]
    result = RUNNER.invoke(app, [*args, "--figure", str(root / "f.png")])
    assert result.exit_code == 0, result.output
    (root / "stdout.txt").write_text(result.stdout)
    return root


def test_ensemble_writes_one_row_per_world_and_its_table(ensemble_run: Path) -> None:
    from edgecut.report.ensemble import ensemble_markdown, load_ensemble

    rows = json.loads((ensemble_run / "t.json").read_text())
    assert [r["world"] for r in rows] == ["world-a", "world-b"]
    assert load_ensemble(ensemble_run / "t.json") == rows  # the report's checks accept it
    for row in rows:
        assert set(row) == ROW_KEYS
        results = json.loads((ensemble_run / "out" / row["world"] / "results.json").read_text())
        expected = ensemble_row(row["world"], results)
        assert {k: v for k, v in row.items() if k != "seconds"} == json.loads(json.dumps(expected))
        assert row["improved_name"] == "paper-contact" and row["n"] == 1 and row["seconds"] > 0
    lines = (ensemble_run / "stdout.txt").read_text().splitlines()
    assert [json.loads(line)["world"] for line in lines[:2]] == ["world-a", "world-b"]
    assert "\n".join(lines[3:]) == ensemble_markdown(rows)
    assert (ensemble_run / "f.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_ensemble_from_json_prints_the_table_of_earlier_rows(
    ensemble_run: Path, tmp_path: Path
) -> None:
    from edgecut.report.ensemble import ensemble_markdown

    rows = json.loads((ensemble_run / "t.json").read_text())
    (tmp_path / "second.json").write_text(json.dumps(rows[:1]))
    files = [str(ensemble_run / "t.json"), str(tmp_path / "second.json")]
    figure = tmp_path / "again.svg"
    result = RUNNER.invoke(app, ["ensemble", "--from-json", *files, "--figure", str(figure)])
    assert result.exit_code == 0, result.output
    assert result.stdout == ensemble_markdown([*rows, rows[0]]) + "\n"
    assert figure.read_text().lstrip().startswith("<?xml")


def test_ensemble_row_names_what_the_results_lack() -> None:
    with pytest.raises(InvalidValueError, match="world 'w': the results have no paired stage"):
        ensemble_row("w", {"classifier": {}})
    rows = {"open_loop": {}, "paper": {}}
    with pytest.raises(InvalidValueError, match="world 'w': the paired stage ran no improved"):
        ensemble_row("w", {"paired": {"rows": rows, "mcnemar": {}}})


def test_run_ensemble_refuses_bad_arguments_before_any_work(tmp_path: Path) -> None:
    from edgecut.config import Scenario

    paper = Scenario.default()
    none = paper.model_copy(
        update={"control": paper.control.model_copy(update={"controller": "none"})}
    )
    out = tmp_path / "out"
    with pytest.raises(InvalidValueError, match="at least one"):
        run_ensemble([], out=out)
    with pytest.raises(InvalidValueError, match="name 'a' 2 times"):
        run_ensemble([("a", paper), ("a", paper)], out=out)
    with pytest.raises(InvalidValueError, match="paired must be an int >= 1; got 0"):
        run_ensemble([("a", paper)], out=out, paired=0)
    with pytest.raises(InvalidValueError, match="world 'b' names no improved controller"):
        run_ensemble([("a", paper), ("b", none)], out=out)
    with pytest.raises(InvalidValueError, match="world 'a' names no improved controller"):
        run_ensemble([("a", paper)], out=out, improved="none")
    assert not out.exists()


@pytest.mark.parametrize("command", ["ablation", "ensemble"])
def test_the_study_commands_explain_themselves_and_list_the_controllers(command: str) -> None:
    from edgecut.control import CONTROLLERS

    out = RUNNER.invoke(app, [command, "--help"], env={"COLUMNS": "200"}).output
    assert f"Example: edgecut {command} " in " ".join(out.split())
    text = " ".join(out.split())
    for name in CONTROLLERS:
        assert name in text, name


def test_ensemble_json_and_figure_may_go_into_the_out_it_is_to_make(tmp_path: Path) -> None:
    world = tmp_path / "w.toml"
    world.write_text('extends = "paper.toml"\n')
    out = tmp_path / "new"
    args = ["ensemble", str(world), "--out", str(out), "--json", str(out / "t.json")]
    result = RUNNER.invoke(app, [*args, "--figure", str(out / "f.png"), "--controller", "sevro"])
    assert result.exit_code == 2
    assert result.stderr.startswith("edgecut: error: --controller 'sevro'")  # paths passed
    args = ["ensemble", str(world), "--out", str(out), "--json", str(out / "sub" / "t.json")]
    result = RUNNER.invoke(app, args)
    assert result.exit_code == 2 and "does not exist (create it first)" in result.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["w.toml"]
