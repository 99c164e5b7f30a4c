"""Every script under scripts/ runs, on tiny sizes, and prints what its docs quote.

Each script runs as ``python scripts/X.py ARGS`` would run it (``runpy`` with ``sys.argv``
set, in this process: the kernels and imports are loaded once), on one shared store of 12
open-loop trials and a classifier trained on it. The measurements the docs quote come from
the same scripts at full size; here only the shape of the output is checked.
"""

from __future__ import annotations

import json
import runpy
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from typer.testing import CliRunner

from edgecut.cli import app

SCRIPTS = Path(__file__).resolve().parent.parent / "scripts"
ROOT = SCRIPTS.parent
RUNNER = CliRunner()


def run_script(
    name: str, *args: str, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> str:
    """Run ``scripts/<name>`` as its ``__main__`` with ``args``; its stdout."""
    monkeypatch.setattr(sys, "argv", [str(SCRIPTS / name), *args])
    monkeypatch.syspath_prepend(str(SCRIPTS))
    capsys.readouterr()
    try:
        runpy.run_path(str(SCRIPTS / name), run_name="__main__")
    except SystemExit as exc:
        assert exc.code in (0, None), capsys.readouterr()
    return capsys.readouterr().out


@pytest.fixture(scope="module")
def store(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """12 open-loop trials run to their end (``edgecut collect``), and a classifier."""
    root = tmp_path_factory.mktemp("scripts")
    for args in (
        ["collect", "--trials", "12", "--out", str(root / "store")],
        ["train", str(root / "store"), "--out", str(root / "classifiers/paper/classifier.json")],
    ):
        (root / "classifiers/paper").mkdir(parents=True, exist_ok=True)
        result = RUNNER.invoke(app, args)
        assert result.exit_code == 0, result.output
    (root / "collect.toml").write_text('extends = "paper.toml"\non_failure = "continue"\n')
    return root


def test_every_script_has_a_test_here() -> None:
    text = Path(__file__).read_text()
    for path in sorted(SCRIPTS.glob("*.py")):
        assert f'"{path.name}"' in text, path.name


def test_clustered_check(capsys: pytest.CaptureFixture[str], monkeypatch) -> None:
    out = run_script(
        "clustered_check.py", "--replicates", "10", capsys=capsys, monkeypatch=monkeypatch
    )
    assert "10 replicates of 40 fruits x 4 segments" in out
    assert "coverage of the 95 % interval: rate" in out and "size at p < 0.05: plain" in out
    assert "power of the clustered test, 20 points:" in out


def test_compare_features(store: Path, capsys: pytest.CaptureFixture[str], monkeypatch) -> None:
    args = [str(store / "store"), "--seeds", "1", "--n-test", "3", "--folds", "3"]
    out = run_script("compare_features.py", *args, capsys=capsys, monkeypatch=monkeypatch)
    lines = out.splitlines()
    assert lines[0] == "12 trials"
    from edgecut.medium import FEATURE_MAPS

    assert [line.split(":")[0].strip() for line in lines[1:]] == list(FEATURE_MAPS)
    assert all("labels validation" in line and "(mean over 1 splits)" in line for line in lines[1:])


def test_contact_signals(store: Path, capsys: pytest.CaptureFixture[str], monkeypatch) -> None:
    args = [str(store / "store"), "--config", str(store / "collect.toml")]
    args += ["--every-n-trials", "4"]
    out = run_script("contact_signals.py", *args, capsys=capsys, monkeypatch=monkeypatch)
    rows = [line for line in out.splitlines() if line.startswith("| ")]
    assert [r.split(" | ")[0][2:] for r in rows[1:]] == [
        "belief", "F·d", "-(cmd - tool)·d", "lag - median", "oracle: true peel depth",
        "ticks: positive / negative",
    ]  # fmt: skip
    assert "3 trials, " in out and "50 ms before 1st peel entry" in rows[0]


def test_contact_signals_refuses_a_store_of_another_scenario(
    store: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    paper = str(ROOT / "configs/paper.toml")
    args = ["contact_signals.py", str(store / "store"), "--config", paper]
    monkeypatch.setattr(sys, "argv", args)
    with pytest.raises(SystemExit, match="the store's config hash is"):
        runpy.run_path(str(SCRIPTS / "contact_signals.py"), run_name="__main__")


def test_tune_controller(store: Path, tmp_path: Path, capsys, monkeypatch) -> None:
    pytest.importorskip("cma")
    args = [str(ROOT / "configs/paper.toml"), "--classifiers", str(store / "classifiers")]
    args += ["--fruits", "1", "--generations", "1", "--popsize", "2", "--workers", "1"]
    out = run_script(
        "tune_controller.py", *args, "--out", str(tmp_path), capsys=capsys, monkeypatch=monkeypatch
    )
    generations = [line for line in out.splitlines() if line.startswith("generation ")]
    assert len(generations) == 1
    assert generations[0].startswith("generation 0: best of generation ")
    history = json.loads((tmp_path / "history.json").read_text())
    assert len(history) == 2 and {h["generation"] for h in history} == {0}
    assert set(history[0]["worlds"]) == {"paper"}
    best = json.loads(out[out.index("{") :])
    assert set(best) == set(history[0]["params"])


def test_success_bound(capsys: pytest.CaptureFixture[str], monkeypatch) -> None:
    args = ["--trials", "2", "--workers", "1", "--check-lost"]
    out = run_script("success_bound.py", *args, capsys=capsys, monkeypatch=monkeypatch)
    lines = out.splitlines()
    assert lines[0].startswith("scenario paper, seed 0, 2 paired fruits, gain 10.0 mm")
    assert lines[1].startswith("lost whatever the controller: {")
    assert lines[2].startswith("searched in the simulator: ")
    assert lines[3].startswith("success bound: ") and lines[3].split()[3:5] == ["/", "2"]
    assert lines[4].startswith("lost fruits stuck in the peel in their first physics step")


def test_profile_trial(capsys: pytest.CaptureFixture[str], monkeypatch) -> None:
    args = ["--trials", "1", "--top", "3"]
    out = run_script("profile_trial.py", *args, capsys=capsys, monkeypatch=monkeypatch)
    assert out.startswith("1 trials (compiled): ") and "µs per control tick" in out
    assert "tottime" in out and "ncalls" in out


def test_compare_physics(capsys: pytest.CaptureFixture[str], monkeypatch) -> None:
    args = ["--trials", "1", "--workers", "1"]
    out = run_script("compare_physics.py", *args, capsys=capsys, monkeypatch=monkeypatch)
    lines = out.splitlines()
    assert lines[0].startswith("compiled 1 trials: ") and lines[1].startswith("python   1 trials")
    assert "outcomes the same on 1 of 1 trials" in out


def test_check_lerobot_writes_its_store(tmp_path: Path, capsys, monkeypatch) -> None:
    """The write step (LeRobot's own check needs torch, outside this environment)."""
    from edgecut.store import TrialStore

    args = ["write", str(tmp_path / "store")]
    out = run_script("check_lerobot.py", *args, capsys=capsys, monkeypatch=monkeypatch)
    assert out.startswith(f"wrote {tmp_path / 'store'}: trials [0, 1, 3, 4] (")
    assert TrialStore(tmp_path / "store", mode="r").indices() == [0, 1, 3, 4]


def test_the_ablation_and_ensemble_table_scripts_are_the_commands(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    from edgecut.report.ensemble import ensemble_markdown, load_ensemble

    rows = ROOT / "docs/control/ensemble-robust.json"
    args = ["--from-json", str(rows)]
    out = run_script("ensemble_table.py", *args, capsys=capsys, monkeypatch=monkeypatch)
    assert out == ensemble_markdown(load_ensemble(rows)) + "\n"
    out = run_script("ablation.py", "--help", capsys=capsys, monkeypatch=monkeypatch)
    assert "Usage: edgecut ablation" in out


def test_the_learning_curve_script_draws_a_log(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    """``plot_learning_curve.py`` on a two-iteration log of ``edgecut learn``'s shape."""
    point = {"reward": 0.5, "success": 0.5, "torn": 0.0, "n": 4}
    log = {
        "curve": [
            {"iteration": 0, "train": point, "eval": point, "episodes": 6, "seconds": 1.0},
            {"iteration": 1, "train": point, "episodes": 14, "seconds": 2.0},
        ]
    }
    (tmp_path / "log.json").write_text(json.dumps(log))
    out = run_script(
        "plot_learning_curve.py",
        str(tmp_path / "log.json"),
        str(tmp_path / "curve.png"),
        capsys=capsys,
        monkeypatch=monkeypatch,
    )
    assert "iteration 0: held-out success 2/4" in out
    assert (tmp_path / "curve.png").stat().st_size > 0


def test_the_paired_test_script_pairs_two_stores_by_seed(
    store: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    """``paired_test.py`` on a store against itself: no discordant pair, p = 1."""
    out = run_script(
        "paired_test.py",
        str(store / "store"),
        str(store / "store"),
        capsys=capsys,
        monkeypatch=monkeypatch,
    )
    assert "paired on 12 fruits: b = 0" in out and "c = 0" in out and "p = 1" in out


@pytest.fixture(scope="module")
def quick_calibration(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A finished ``edgecut calibrate --quick`` folder."""
    out = tmp_path_factory.mktemp("calibration") / "cal"
    result = RUNNER.invoke(app, ["calibrate", "--quick", "--out", str(out), "--workers", "1"])
    assert result.exit_code == 0, result.output
    return out


def test_the_holdout_check_script_reads_a_calibration_folder(
    quick_calibration: Path,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    out = quick_calibration
    text = run_script(
        "holdout_check.py", str(out), "--json", str(tmp_path / "h.json"),
        capsys=capsys, monkeypatch=monkeypatch,
    )  # fmt: skip
    assert "wave 2: within 2 (mean z²), fitted -> corrected; factor" in text
    table = json.loads((tmp_path / "h.json").read_text())
    assert table, "the script wrote an empty table"


def test_the_resimulate_script_runs_a_predictive_in_fruit_sessions(
    quick_calibration: Path,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    sessions = str(ROOT / "configs/calibrated/base-sessions.toml")
    args = [str(quick_calibration), "--config", sessions, "--out", str(tmp_path / "k4")]
    text = run_script(
        "resimulate_predictive.py", *args, "--draws", "2", "--workers", "1",
        "--json", str(tmp_path / "k4.json"), capsys=capsys, monkeypatch=monkeypatch,
    )  # fmt: skip
    assert "dataset.success" in text and "observed 0.495" in text
    assert "closed_loop.success" in text and "at or past it:" in text
    table = json.loads((tmp_path / "k4.json").read_text())
    draws = [json.loads(p.read_text()) for p in sorted((tmp_path / "k4").glob("p*.json"))]
    assert len(draws) == 2
    for draw in draws:  # the draws cut 4 to a fruit
        assert draw["meta"]["config"] == sessions
    # The tail counts the draws that have a closed loop: a quick calibration's draw whose
    # dataset is all one outcome has no classifier, so none (which draws do depends on the
    # machine's BLAS through the calibration: docs/simulator.md).
    with_closed_loop = [
        d for d in draws if d["result"]["statistics"]["closed_loop.success"] is not None
    ]
    assert table["closed_loop.success"]["tail"]["draws"] == len(with_closed_loop)
    assert table["dataset.success"]["tail"]["draws"] == 2
    # Without --config: the draws again in their own scenario, the same statistics.
    run_script(
        "resimulate_predictive.py", str(quick_calibration), "--out", str(tmp_path / "again"),
        "--draws", "1", "--workers", "1", capsys=capsys, monkeypatch=monkeypatch,
    )  # fmt: skip
    run_script(
        "resimulate_predictive.py", str(quick_calibration), "--out", str(tmp_path / "again"),
        "--files", "sims/*/w1-0000.json", "--draws", "1", "--workers", "1",
        capsys=capsys, monkeypatch=monkeypatch,
    )  # fmt: skip
    (prior,) = sorted((tmp_path / "again").glob("*-w1-0000.json"))
    first = sorted(quick_calibration.glob("sims/*/w1-0000.json"))[0]
    stored_prior = json.loads(first.read_text())["result"]["statistics"]
    assert json.loads(prior.read_text())["result"]["statistics"] == stored_prior
    again = json.loads((tmp_path / "again/p000.json").read_text())
    stored = json.loads((quick_calibration / "predictive/p000.json").read_text())
    assert again["result"]["statistics"] == stored["result"]["statistics"]
    assert again["result"]["outcomes"] == stored["result"]["outcomes"]
    own = str(ROOT / "configs/calibrated/base.toml")
    with pytest.raises(Exception, match="the calibration's own scenario"):
        run_script(
            "resimulate_predictive.py", str(quick_calibration), "--config", own,
            "--out", str(tmp_path / "same"), capsys=capsys, monkeypatch=monkeypatch,
        )  # fmt: skip


def test_the_ship_script_labels_a_calibrations_worlds_and_keeps_their_physics(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    from edgecut.calibrate.ensemble import load_worlds
    from edgecut.config import load_scenario

    cal = ROOT / "calibrations/paper-all-sessions"
    config, folder = tmp_path / "shipped.toml", tmp_path / "shipped"
    run_script(
        "ship_world.py", str(cal), "--name", "shipped", "--label", "A labelled world.",
        "--config", str(config), "--ensemble", str(folder),
        capsys=capsys, monkeypatch=monkeypatch,
    )  # fmt: skip

    def physics(path: Path) -> dict[str, object]:
        data = load_scenario(path).to_dict()
        return {k: v for k, v in data.items() if k not in ("name", "description")}

    assert physics(config) == physics(cal / "representative.toml")
    assert load_scenario(config).name == "shipped"
    header = config.read_text().splitlines()
    assert header[0] == "# A labelled world."
    assert any(line.startswith("# Conditioned on: targets 'paper-all'") for line in header)
    worlds = load_worlds([folder])  # checked, and no two of one name
    originals = sorted((cal / "ensemble").glob("world-*.toml"))
    assert [w.name for w in worlds] == [f"world-{k:02d}" for k in range(1, len(originals) + 1)]
    for world, original in zip(worlds, originals, strict=True):
        assert physics(world.path) == physics(original)
        assert world.scenario.name.startswith("shipped-posterior-")
    # --draw: a predictive draw as the shipped world, the representative beside it.
    drawn, rep = tmp_path / "drawn.toml", tmp_path / "drawn" / "representative.toml"
    run_script(
        "ship_world.py", str(cal), "--name", "drawn", "--label", "A chosen draw.",
        "--config", str(drawn), "--ensemble", str(tmp_path / "drawn"), "--draw", "p003",
        "--representative", str(rep), capsys=capsys, monkeypatch=monkeypatch,
    )  # fmt: skip
    assert physics(rep) == physics(cal / "representative.toml")
    assert load_scenario(rep).name == "drawn-representative"
    text = drawn.read_text()
    assert "Shipped from " in text and "predictive/p003.json (model 'foam'" in text
    assert "# Conditioned on: targets 'paper-all'" in text
    assert physics(drawn) != physics(rep)
    with pytest.raises(Exception, match="--draw and --representative go together"):
        run_script(
            "ship_world.py", str(cal), "--name", "x", "--label", "y", "--config",
            str(tmp_path / "x.toml"), "--ensemble", str(tmp_path / "x"), "--draw", "p003",
            capsys=capsys, monkeypatch=monkeypatch,
        )  # fmt: skip
    with pytest.raises(Exception, match="expected a finished calibration folder"):
        run_script(
            "ship_world.py", str(tmp_path), "--name", "x", "--label", "y",
            "--config", str(tmp_path / "x.toml"), "--ensemble", str(tmp_path / "x"),
            capsys=capsys, monkeypatch=monkeypatch,
        )  # fmt: skip


def test_the_nearest_draws_script_ranks_a_calibrations_draws(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    cal = ROOT / "calibrations/paper-all-sessions"
    text = run_script(
        "nearest_draws.py", str(cal), "--top", "3", "--json", str(tmp_path / "n.json"),
        capsys=capsys, monkeypatch=monkeypatch,
    )  # fmt: skip
    assert "CL.ok" in text and "CL.early" in text
    rows = json.loads((tmp_path / "n.json").read_text())
    assert len(rows) == 3
    assert [r["all"] for r in rows] == sorted(r["all"] for r in rows)
    for r in rows:
        assert r["all"] == pytest.approx(r["fitted"] + r["held_out"])
        assert 0.0 <= r["fitted_quantile"] <= 1.0
    # A draw that is the paper itself on every count is at distance 0.
    from nearest_draws import distances, noise_models

    from edgecut.calibrate.targets import targets_from_dict

    plan = json.loads((cal / "calibration.json").read_text())
    summary = json.loads((cal / "summary.json").read_text())
    targets = targets_from_dict(plan["targets"])
    observed = targets.observed()
    trials = {n: targets.trials(n) for n in ("closed_loop.early_peel_failures",)}
    model = noise_models(summary)["foam"]
    d = distances(dict(observed), model, observed, trials)
    assert d["all"] == pytest.approx(0.0, abs=1e-12)
    off = {**observed, "closed_loop.success": observed["closed_loop.success"] - 0.2}
    assert distances(off, model, observed, trials)["fitted"] > 1.0
    # The closed loop's own distance sees only the closed loop's counts.
    trials = {n: targets.trials(n) for n in ("closed_loop.success", "nominal.success")}
    assert d["closed_loop"] == pytest.approx(0.0, abs=1e-12)
    assert distances(off, model, observed, trials)["closed_loop"] > 1.0
    nominal = {**observed, "nominal.success": observed["nominal.success"] + 0.3}
    assert distances(nominal, model, observed, trials)["closed_loop"] == pytest.approx(0.0)
    # --by closed-loop orders by it.
    run_script(
        "nearest_draws.py", str(cal), "--by", "closed-loop", "--json", str(tmp_path / "c.json"),
        capsys=capsys, monkeypatch=monkeypatch,
    )  # fmt: skip
    rows = json.loads((tmp_path / "c.json").read_text())
    assert [r["closed_loop"] for r in rows] == sorted(r["closed_loop"] for r in rows)


def _ablation(path: Path, robust: int, memory: int, beyond: int = 0) -> Path:
    """A minimal ``ablation.json`` of a fruit session: 10 fruits of 4 segments."""

    def ctl(success: int, torn: int, first: int) -> dict:
        return {
            "success": success,
            "failures": {"stuck_in_peel": 40 - success - torn, "segment_torn": torn},
            "by_segment": [{"segment": 0, "success": first, "trials": 10}],
            "vs_robust_clustered": {
                "b": 3,
                "c": 5,
                "p": 0.4,
                "difference": -0.05,
                "difference_ci": [-0.15, 0.05],
            },  # fmt: skip
        }

    table = {
        "trials": 10,
        "segments_per_fruit": 4,
        "rows": {"paper": ctl(20, 1, 5), "robust": ctl(robust, 2, 8), "memory": ctl(memory, 3, 8)},
        "success_bound": {
            "bound": 38,
            "shares": {
                "robust": {"share": robust / 38, "beyond": 0},
                "memory": {"share": (memory - beyond) / 38, "beyond": beyond},
            },
            "later_shares": {"robust": {"bound": 28, "share": 0.9, "beyond": 0}},
        },
    }
    path.mkdir(parents=True)
    (path / "ablation.json").write_text(json.dumps(table))
    return path


def test_the_session_table_puts_every_world_in_one_table(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    a = _ablation(tmp_path / "a", robust=34, memory=30)
    b = _ablation(tmp_path / "b", robust=36, memory=37, beyond=1)
    text = run_script(
        "session_table.py", f"alpha={a}", f"beta={b / 'ablation.json'}", "--in-sample", "alpha",
        "--json", str(tmp_path / "rows.json"), capsys=capsys, monkeypatch=monkeypatch,
    )  # fmt: skip
    lines = text.splitlines()
    assert lines[0].startswith("| world | paper | robust | memory | bound")
    assert lines[2].startswith("| alpha (in-sample) | 20 | 34 | 30 | 38 / 40 | 89.5 % / 90.0 % |")
    assert "94.7 % (+1) / -" in lines[3]  # memory: 36 savable of 38, one beyond
    assert "3 / 5; p = 0.4, -5.0 (-15.0 to +5.0) pts" in lines[3] and lines[3].endswith("| 3 / 1 |")
    rows = json.loads((tmp_path / "rows.json").read_text())
    assert [r["first_segment"] for r in rows] == [{"candidate": 8, "robust": 8}] * 2
    for bad, message in (
        (["nolabel"], "expected LABEL=PATH"),
        ([f"x={tmp_path / 'none'}"], "does not exist"),
        ([f"alpha={a}", "--in-sample", "gamma"], "--in-sample names no run: gamma"),
    ):
        monkeypatch.setattr(sys, "argv", ["session_table.py", *bad])
        with pytest.raises(SystemExit, match=message):
            runpy.run_path(str(SCRIPTS / "session_table.py"), run_name="__main__")


def test_the_memory_yardstick_moves_the_edge_by_the_fruits_true_sphere(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    import dataclasses
    from types import SimpleNamespace

    monkeypatch.syspath_prepend(str(SCRIPTS))
    from oracle_memory import SphereFeedforward

    from edgecut.config import Scenario
    from edgecut.robot import Pose
    from edgecut.sim.fruit import FruitSampler

    nominal_fruit = FruitSampler.from_scenario(Scenario.default()).nominal()
    knife = SimpleNamespace(edge_mid_in_tool=np.zeros(3))
    edge = nominal_fruit.center + np.array([0.0, 0.0, -0.045])
    pose = Pose.from_array([*edge, 1.0, 0.0, 0.0, 0.0]).as_array()

    def shift(fruit: Any) -> float:
        env = SimpleNamespace(fruit=fruit, nominal_fruit=nominal_fruit, knife=knife)
        return SphereFeedforward(None, env, 1.0).shift(pose)

    assert shift(nominal_fruit) == pytest.approx(0.0, abs=1e-15)
    smaller = dataclasses.replace(nominal_fruit, radius=nominal_fruit.radius - 0.003)
    assert shift(smaller) == pytest.approx(0.003)  # the peel 3 mm nearer: move 3 mm in
    lower = dataclasses.replace(nominal_fruit, center=nominal_fruit.center - [0.0, 0.0, 0.002])
    assert shift(lower) == pytest.approx(-0.002)  # the fruit 2 mm lower under this edge
    for bad, message in (
        (["--config", "x.toml", "--run", str(tmp_path), "--alpha", "a"], "comma-separated"),
        (["--config", "x.toml", "--run", str(tmp_path), "--alpha", "3"], r"in \[0.0, 2.0\]"),
        (["--config", "x.toml", "--run", str(tmp_path)], "no ablation.json"),
    ):
        monkeypatch.setattr(sys, "argv", ["oracle_memory.py", *bad])
        with pytest.raises(SystemExit, match=message):
            runpy.run_path(str(SCRIPTS / "oracle_memory.py"), run_name="__main__")


def test_the_setpoint_yardstick_scores_choices_made_on_earlier_segments(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.syspath_prepend(str(SCRIPTS))
    from setpoint_memory import choose

    # Two set points, two fruits of three segments. Fruit 0: the second set point wins
    # every segment; fruit 1: both fail its first segment, the first wins the rest.
    ok = np.array(
        [
            [[0, 0, 0], [0, 1, 1]],  # robust at its own set point (the tie-break)
            [[1, 1, 1], [0, 0, 0]],
        ]
    )
    scores = choose(ok)
    assert scores["robust"] == 2 and scores["segments"] == 4
    # Fruit 0 picks the second from segment 1 on (2); fruit 1 ties and keeps robust (2).
    assert scores["chosen_on_earlier_segments"] == 4
    assert scores["chosen_on_first_segment"] == 4
    assert scores["best_per_fruit_after_the_fact"] == 4
    for bad, message in (
        (["--setpoints", "x"], "comma-separated"),
        (["--setpoints", "0"], r"in \[0.01, 0.99\]"),
        ([], "no ablation.json"),
    ):
        argv = ["--config", "x.toml", "--run", "/nonexistent", "--out", "/tmp/x", *bad]
        monkeypatch.setattr(sys, "argv", ["setpoint_memory.py", *argv])
        with pytest.raises(SystemExit, match=message):
            runpy.run_path(str(SCRIPTS / "setpoint_memory.py"), run_name="__main__")
    # A choice fixed per fruit never beats the best one fixed after the fact.
    rng = np.random.default_rng(0)
    for _ in range(20):
        s = choose(rng.integers(0, 2, (3, 5, 4)))
        assert s["chosen_on_first_segment"] <= s["best_per_fruit_after_the_fact"]
        assert s["robust"] <= s["best_per_fruit_after_the_fact"]


def test_the_yardsticks_shared_checks_name_the_option(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    assert (SCRIPTS / "_yardstick.py").is_file()
    monkeypatch.syspath_prepend(str(SCRIPTS))
    from _yardstick import floats, require_run

    assert floats("0.5,1", "--alpha", 0.0, 2.0) == [0.5, 1.0]
    with pytest.raises(SystemExit, match="--alpha: expected comma-separated numbers"):
        floats("half", "--alpha", 0.0, 2.0)
    with pytest.raises(SystemExit, match=r"--setpoints: expected numbers in \[0.01, 0.99\]"):
        floats("1.5", "--setpoints", 0.01, 0.99)
    with pytest.raises(SystemExit, match="no ablation.json; expected an edgecut ablation run"):
        require_run(tmp_path)
    for name in ("ablation.json", "protocol/classifier.json", "store/robust"):
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_text("{}")
    require_run(tmp_path)


def test_the_yardsticks_row_counts_later_segments_and_pairs_by_fruit(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.syspath_prepend(str(SCRIPTS))
    from _yardstick import against_robust, versus_text

    # Two fruits of three segments: the yardstick wins fruit 0's second segment and loses
    # fruit 1's first; robust succeeds on the first segments of both only.
    outcomes = ["success", "success", "stuck_in_peel", "torn", "stuck_in_peel", "success"]
    base = np.array([1.0, 0.0, 0.0, 1.0, 0.0, 0.0])
    clusters = np.array([0, 0, 0, 1, 1, 1])
    row = against_robust(outcomes, base, clusters, 3)
    assert row["outcomes"] == {"success": 3, "stuck_in_peel": 2, "torn": 1}
    assert row["success"] == 3 and row["later_success"] == 2
    assert row["robust_later_success"] == 0
    vs = row["versus_robust"]
    assert (vs["b"], vs["c"]) == (2, 1)  # the yardstick alone / robust alone
    assert vs["clusters"] == 2
    assert versus_text(vs).startswith("against robust b / c 2 / 1, clustered p = ")


def test_the_wall_yardstick_finds_the_offset_that_keeps_the_edge_off_the_peel(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.syspath_prepend(str(SCRIPTS))
    from wall_oracle import WallFloor, edge_depth_at, nominal_path, wall_offset

    from edgecut.campaign import TrialSpec
    from edgecut.config import load_scenario
    from edgecut.robot import Pose
    from edgecut.sim import CuttingEnv

    sc = load_scenario(ROOT / "configs/paper.toml")
    env = CuttingEnv(sc)
    poses, ticks = nominal_path(env, TrialSpec.from_scenario(sc).dmp_dict, 3)
    assert len(ticks) == 24 and ticks[-1] == len(poses) - 1
    for j in (50, 150, 350):
        n = Pose.from_array(poses[j]).matrix[:, 1]
        near, far = wall_offset(env, poses[j], 0.001, 0.01), wall_offset(env, poses[j], 0.002, 0.01)
        assert -0.01 < near < 0.01
        assert edge_depth_at(env, poses[j], near * n) == pytest.approx(-0.001, abs=1e-5)
        assert far == pytest.approx(near + 0.001, abs=2e-4)  # the wall is about a plane here
    # An edge pushed out through the rind is past the peel, never "clear".
    assert edge_depth_at(env, poses[50], -0.05 * Pose.from_array(poses[50]).matrix[:, 1]) > 0
    floor = WallFloor(None, look=6)
    floor.profile, floor.ticks = np.arange(10.0), [0, 9, 30]
    assert floor.floor(0) == 2.0 and floor.floor(1) == 5.0  # ticks 0..6 and 9..15, every 3rd
    assert floor.floor(2) == 9.0 and floor.floor(3) == -np.inf  # past the profile's end
    for bad, message in (
        (["--margin", "x"], "comma-separated"),
        (["--margin", "0.5"], r"in \[0.0, 0.01\]"),
        (["--source", "both"], "expected this, earlier, nominal"),
        ([], "no ablation.json"),
    ):
        argv = ["--config", "x.toml", "--run", str(tmp_path), *bad]
        monkeypatch.setattr(sys, "argv", ["wall_oracle.py", *argv])
        with pytest.raises(SystemExit, match=message):
            runpy.run_path(str(SCRIPTS / "wall_oracle.py"), run_name="__main__")


def test_the_probe_check_recovers_the_touch_model_it_fits(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.syspath_prepend(str(SCRIPTS))
    from flat_probe import fit

    rng = np.random.default_rng(0)
    d = rng.uniform(-0.008, 0.001, 400)
    rise = 0.9 + 1700.0 * np.clip(d + 0.004, 0.0, 0.004)
    r = fit(np.column_stack([d, rise]), 0.004)
    assert r["stiffness"] == pytest.approx(1700.0) and r["free_force"] == pytest.approx(0.9)
    assert r["fitted"]["error_sd"] < 1e-9 and r["default"]["error_sd"] > 0.0
    with pytest.raises(SystemExit, match="inside the window"):
        fit(np.array([[-0.01, 0.0], [0.002, 9.0]]), 0.004)
    for bad, message in (
        (["--decisions", "x"], "comma-separated"),
        (["--decisions", "23"], r"in \[0, 22\]"),
        (["--depth", "0.02"], "--depth"),
        ([], "no ablation.json"),
    ):
        argv = ["--config", "x.toml", "--run", str(tmp_path), *bad]
        monkeypatch.setattr(sys, "argv", ["flat_probe.py", *argv])
        with pytest.raises(SystemExit, match=message):
            runpy.run_path(str(SCRIPTS / "flat_probe.py"), run_name="__main__")
