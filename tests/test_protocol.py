"""End-to-end: the reproduce protocol and the command line, with small trial counts."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from typer.testing import CliRunner

from edgecut.cli import app
from edgecut.config import load_scenario
from edgecut.exceptions import ConfigError, InvalidValueError
from edgecut.protocol import QUICK_SIZES, ProtocolSizes, outcome_summary, reproduce, stage_seed
from edgecut.report import write_reproduce_report

RUNNER = CliRunner()
TINY = ProtocolSizes(nominal=2, dataset=12, n_test=3, n_folds=3, closed_loop=3)

SUMMARY_KEYS = {"trials", "success", "success_rate", "ci95", "failures"}
CONFUSION_KEYS = {"tp", "fn", "fp", "tn", "sensitivity", "specificity", "misclassification"}


def without_timings(results: dict) -> dict:
    out = dict(results)
    out.pop("wall_s")
    out.pop("stages_s")
    return out


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("quick")
    result = RUNNER.invoke(
        app, ["reproduce", "--quick", "--out", str(out), "--workers", "2", "--no-render"]
    )
    assert result.exit_code == 0, result.output
    return out


def test_reproduce_writes_results_tables_figures_and_report(quick_run: Path) -> None:
    results = json.loads((quick_run / "results.json").read_text())
    for stage in ("nominal", "dataset", "open_loop", "closed_loop"):
        assert SUMMARY_KEYS <= set(results[stage]), stage
    assert results["nominal"]["trials"] == QUICK_SIZES.nominal
    assert results["dataset"]["trials"] == QUICK_SIZES.dataset
    assert results["closed_loop"]["trials"] == QUICK_SIZES.closed_loop
    for part in ("validation", "test"):
        assert CONFUSION_KEYS <= set(results["classifier"][part])
    c = results["classifier"]["test"]
    assert c["tp"] + c["fn"] + c["fp"] + c["tn"] == QUICK_SIZES.n_test * 24
    for key in ("config", "seed", "edgecut_version", "wall_s"):
        assert key in results
    assert results["blas"] and all(b["library"] for b in results["blas"])
    assert (quick_run / "tables.md").read_text().count("|") > 20
    html = (quick_run / "report.html").read_text()
    assert "Table I" in html and "Table II" in html
    assert (quick_run / "figures" / "summary_statistics.png").is_file()
    assert (quick_run / "classifier.json").is_file()


def test_same_seed_gives_the_same_results_with_one_and_two_workers(
    quick_run: Path, tmp_path: Path
) -> None:
    one = reproduce(out=tmp_path / "one", sizes=QUICK_SIZES, workers=1, progress=False)
    two = json.loads((quick_run / "results.json").read_text())
    assert without_timings(one.results) == without_timings(two)


def test_paired_runs_open_and_closed_loop_on_the_same_fruits(tmp_path: Path) -> None:
    res = reproduce(out=tmp_path, sizes=TINY, paired=3, progress=False)
    open_seeds = [r.seed for r in res.records["paired_open"]]
    closed_seeds = [r.seed for r in res.records["paired_paper"]]
    assert open_seeds == closed_seeds
    assert all(r.controller == "open_loop" for r in res.records["paired_open"])
    assert all(r.controller == "paper" for r in res.records["paired_paper"])
    paired = res.results["paired"]
    assert paired["n"] == 3
    bound = paired["success_bound"]
    assert bound["fruits"] == 3 and bound["bound"] == 3 - sum(bound["lost"].values())
    # No controller succeeds on more fruits than the bound allows, and the tables say it.
    for stage in ("paired_open", "paired_paper"):
        assert sum(r.success for r in res.records[stage]) <= bound["bound"]
    from edgecut.report import tables_markdown

    assert f"Success bound: at most {bound['bound']} / 3" in tables_markdown(res.results)
    # Each share counts the successes on the fruits the bound counts savable; beside it,
    # those beyond it (none: the bound bounds).
    assert set(bound["shares"]) == {"open_loop", "paper", "robust"}
    for stage, name in (("paired_open", "open_loop"), ("paired_paper", "paper")):
        split = bound["shares"][name]
        assert split["savable"] + split["beyond"] == sum(r.success for r in res.records[stage])
        assert split["beyond"] == 0
    assert "Of the bound (successes on the fruits it counts savable" in tables_markdown(res.results)
    test = paired["mcnemar"]["paper_vs_open_loop"]
    assert 0.0 <= test["p"] <= 1.0
    assert test["b"] + test["c"] <= 3


def test_stage_seeds_differ_and_are_stable() -> None:
    seeds = {stage_seed(0, s) for s in ("nominal", "dataset", "closed_loop", "paired")}
    assert len(seeds) == 4
    assert stage_seed(0, "dataset") == stage_seed(0, "dataset")
    assert stage_seed(0, "dataset") != stage_seed(1, "dataset")


def test_outcome_summary_counts_failures_by_mode() -> None:
    class R:
        def __init__(self, outcome: str, t: float = 2.0) -> None:
            self.outcome = outcome
            self.success = outcome == "success"
            self.outcome_time = t
            self.t: list[float] = []
            self.truth: dict[str, object] = {}

    recs = [R("success"), R("success"), R("stuck_in_peel", 0.5), R("segment_torn")]
    s = outcome_summary(recs)  # type: ignore[arg-type]
    assert s["trials"] == 4 and s["success"] == 2 and s["success_rate"] == 0.5
    assert s["failures"] == {"stuck_in_peel": 1, "segment_torn": 1, "aborted": 0}
    assert s["early_failures"] == 1
    lo, hi = s["ci95"]
    assert 0.0 < lo < 0.5 < hi < 1.0


@pytest.mark.parametrize(
    "command",
    [
        "reproduce",
        "demo",
        "fit-dmp",
        "collect",
        "train",
        "evaluate",
        "run",
        "report",
        "export",
        "import",
    ],
)
def test_every_command_explains_itself_with_an_example(command: str) -> None:
    result = RUNNER.invoke(app, [command, "--help"])
    assert result.exit_code == 0
    assert "Example" in result.output


def test_errors_are_one_line_without_traceback(tmp_path: Path) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "x"\nradius_typo = 3\n')
    result = RUNNER.invoke(app, ["reproduce", "--config", str(bad), "--out", str(tmp_path)])
    assert result.exit_code == 2
    lines = [line for line in result.output.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("edgecut: error:")
    assert "radius_typo" in lines[0]
    assert "Traceback" not in result.output


def test_demo_fit_dmp_and_run_from_the_command_line(tmp_path: Path) -> None:
    demo = tmp_path / "demo.csv"
    dmp = tmp_path / "dmp.json"
    assert RUNNER.invoke(app, ["demo", "--out", str(demo)]).exit_code == 0
    assert demo.read_text().splitlines()[0] == "t,x,y,z,qw,qx,qy,qz"
    result = RUNNER.invoke(app, ["fit-dmp", str(demo), "--out", str(dmp)])
    assert result.exit_code == 0, result.output
    result = RUNNER.invoke(app, ["run", "--seed", "1", "--dmp", str(dmp)])
    assert result.exit_code == 0, result.output
    assert result.output.startswith("seed 1: ")


def test_every_named_controller_builds_and_unknown_names_list_the_known(
    quick_run: Path,
) -> None:
    from edgecut.control import PolicyController, RadialSchedule
    from edgecut.control.contact_estimator import ContactEstimator
    from edgecut.control.memory import FruitMemory
    from edgecut.exceptions import UnknownNameError
    from edgecut.medium import MediumClassifier
    from edgecut.protocol import CONTROLLERS, make_controller

    model = MediumClassifier.load(quick_run / "classifier.json")
    assert model.pulp_belief_ is not None and 0.0 < model.pulp_belief_ < 1.0
    center = [0.68, -0.06, -0.28]
    for name, spec in CONTROLLERS.items():
        ctl = make_controller(name, model.to_dict(), [0.0, 1.0, 0.0], center=center)
        inner = getattr(ctl, "inner", ctl)
        assert isinstance(inner.schedule, RadialSchedule) == (spec.direction == "radial")
        if spec.law == "policy":  # a learned policy (tests/test_policy.py)
            assert isinstance(ctl, PolicyController) and ctl.name == name
            continue
        if spec.estimator is not None:  # the RoboNinja-style peer: no law, no classifier
            assert isinstance(ctl, ContactEstimator) and ctl.name == name
            assert ctl.gains == spec.estimator
            continue
        assert isinstance(ctl, FruitMemory) == (spec.memory is not None)
        assert ctl.name == name and inner.law == spec.law
        assert hasattr(ctl, "path_rate") == spec.recovery
        expected = {"pulp_belief": model.pulp_belief_, "half": 0.5}.get(
            spec.setpoint if isinstance(spec.setpoint, str) else "", spec.setpoint
        )
        assert inner.setpoint == expected
        assert inner.contact_gain == spec.contact_gain
        assert (inner.force_estimate is not None) == (spec.contact_gain > 0.0)
    with pytest.raises(UnknownNameError, match="servo-side-normal"):
        make_controller("servo2", model.to_dict(), [0.0, 1.0, 0.0])
    old = model.to_dict()
    old.pop("pulp_belief")
    with pytest.raises(InvalidValueError, match="pulp_belief"):
        make_controller("servo", old, [0.0, 1.0, 0.0])
    assert make_controller("paper", old, [0.0, 1.0, 0.0]).law == "proportional"
    with pytest.raises(InvalidValueError, match="center="):
        make_controller("paper-contact-radial", model.to_dict(), [0.0, 1.0, 0.0])


def test_improved_controller_runs_on_the_paper_controllers_fruits(quick_run: Path) -> None:
    results = json.loads((quick_run / "results.json").read_text())
    improved = results["improved"]
    assert improved["controller"] == "robust"
    assert improved["trials"] == results["closed_loop"]["trials"]
    vs = improved["vs_paper"]
    assert vs["b"] + vs["c"] <= improved["trials"]
    assert "Closed-loop (robust)" in (quick_run / "tables.md").read_text()


def test_the_report_has_a_page_for_the_improved_controller(quick_run: Path) -> None:
    page = (quick_run / "report.html").read_text()
    assert "Beyond the paper" in page
    assert "The controller &#x27;robust&#x27;" in page or "The controller 'robust'" in page


def test_the_command_line_lists_every_named_controller() -> None:
    from edgecut.protocol import CONTROLLERS

    for command in ("run", "reproduce"):
        # Wide enough that rich does not split a long name at its hyphens.
        out = RUNNER.invoke(app, [command, "--help"], env={"COLUMNS": "200"}).output
        text = " ".join(out.split())
        for name in CONTROLLERS:
            assert name in text, (command, name)


@pytest.mark.parametrize("fmt", ["mcap", "sqlite3"])
def test_a_campaign_exported_to_a_bag_retrains_to_the_same_coefficients(
    quick_run: Path, tmp_path: Path, fmt: str
) -> None:
    from edgecut.medium import MediumClassifier, SnapshotDataset
    from edgecut.store import TrialStore, export_rosbag, import_rosbag

    store = TrialStore(quick_run / "store" / "dataset")
    original = list(store.records())
    back = import_rosbag(export_rosbag(store, tmp_path / "bag", fmt=fmt))  # type: ignore[arg-type]
    assert [r.label for r in back] == [r.label for r in original]
    a = MediumClassifier().fit_dataset(SnapshotDataset.from_records(original))
    b = MediumClassifier().fit_dataset(SnapshotDataset.from_records(back))
    assert a.coef_.tobytes() == b.coef_.tobytes()
    assert a.intercept_.tobytes() == b.intercept_.tobytes()


def test_ablation_runs_every_named_controller_on_the_paired_fruits(tmp_path: Path) -> None:
    from edgecut.protocol import CONTROLLERS

    res = reproduce(out=tmp_path, sizes=TINY, paired=1, ablation=True, progress=False)
    write_reproduce_report(res, render=False)
    rows = res.results["paired"]["rows"]
    assert set(rows) == {"open_loop", *CONTROLLERS}
    seeds = {name: [r.seed for r in res.records[f"paired_{name}"]] for name in CONTROLLERS}
    assert len({tuple(v) for v in seeds.values()}) == 1, "every controller on the same fruits"
    tests = res.results["paired"]["mcnemar"]
    assert all(f"{n}_vs_open_loop" in tests for n in CONTROLLERS)
    tables = (tmp_path / "tables.md").read_text()
    assert "servo-side-normal" in tables and "servo-recover" in tables
    with pytest.raises(InvalidValueError, match="ablation needs paired"):
        reproduce(out=tmp_path / "x", sizes=TINY, ablation=True, progress=False)


def test_the_scenarios_control_table_chooses_the_improved_controller(tmp_path: Path) -> None:
    from edgecut.config import Scenario

    base = Scenario.default()
    chosen = base.model_copy(
        update={"control": base.control.model_copy(update={"controller": "servo-raw"})}
    )
    res = reproduce(chosen, out=tmp_path / "a", sizes=TINY, progress=False)
    assert res.results["improved"]["controller"] == "servo-raw"
    assert res.results["config"]["control"] == {"controller": "servo-raw"}
    # The argument overrides the file; "none" runs the paper's controller only.
    res = reproduce(chosen, out=tmp_path / "b", sizes=TINY, improved="none", progress=False)
    assert "improved" not in res.results
    assert "improved" not in res.records


def test_the_default_arm_of_the_force_estimate_is_one_per_thread() -> None:
    import threading

    from edgecut.control.registry import _pr2_arm

    here = _pr2_arm()
    assert _pr2_arm() is here
    other: list[object] = []
    t = threading.Thread(target=lambda: other.append(_pr2_arm()))
    t.start()
    t.join()
    assert other and other[0] is not here


def test_a_scenario_file_naming_no_controller_is_refused_before_any_work(tmp_path: Path) -> None:
    config = tmp_path / "typo.toml"
    config.write_text('extends = "paper.toml"\n\n[control]\ncontroller = "sevro"\n')
    out = tmp_path / "out"
    result = RUNNER.invoke(
        app, ["reproduce", "--quick", "--config", str(config), "--out", str(out)]
    )
    assert result.exit_code == 2
    assert "typo.toml" in result.output and "'sevro'" in result.output
    assert not out.exists()
    with pytest.raises(ConfigError, match="control.controller"):
        reproduce(load_scenario(config), out=tmp_path / "lib", sizes=TINY, progress=False)
    assert not (tmp_path / "lib").exists()
