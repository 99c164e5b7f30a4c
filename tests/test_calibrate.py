"""edgecut calibrate: targets, priors, emulators, posterior draws, scenario files, the command."""

from __future__ import annotations

import json
import math
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from _factories import random_record
from hypothesis import given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from edgecut.calibrate.emulate import Emulator, NoiseModel, implausibility
from edgecut.calibrate.ensemble import to_toml
from edgecut.calibrate.posterior import Posterior
from edgecut.calibrate.priors import Parameter, Priors, load_priors
from edgecut.calibrate.simulate import statistics_of, targets_from_store
from edgecut.calibrate.targets import Sizes, load_targets, targets_from_dict
from edgecut.cli import app
from edgecut.config import Scenario, config_dir, load_scenario
from edgecut.exceptions import ConfigError, InvalidValueError
from edgecut.store import TrialStore

PAPER_TARGETS = config_dir() / "targets" / "paper.toml"
PAPER_PRIORS = config_dir() / "priors" / "paper.toml"


def test_the_paper_targets_are_the_papers_numbers() -> None:
    t = load_targets(PAPER_TARGETS)
    obs = t.observed()
    assert obs["nominal.success"] == 0.2 and obs["nominal.stuck"] == 0.7
    assert obs["dataset.success"] == pytest.approx(55 / 111)
    assert obs["table1.test_sensitivity"] == pytest.approx(174 / 240)
    assert obs["table1.test_specificity"] == pytest.approx(199 / 264)
    assert obs["closed_loop.success"] == 0.72
    # The closed loop is held out: predicted, never fitted.
    assert t.held_out("closed_loop.success") and "closed_loop.success" not in t.fitted()
    assert t.fitted() == [
        "nominal.success",
        "nominal.stuck",
        "dataset.success",
        "table1.validation_misclassification",
        "table1.test_sensitivity",
        "table1.test_specificity",
    ]


@pytest.mark.parametrize(
    ("change", "match"),
    [
        ({"dataset": {"success": 200}}, "exceeds sizes.dataset"),
        ({"nominal": {"success": 5, "stuck": 6}}, "exceeds sizes.nominal"),
        ({"dataset": None}, "table1 needs the dataset"),
        ({"color": "red"}, "color"),
        ({"closed_loop": {"success": 36, "early_peel_failures": 20}}, "exceeds the 14 failures"),
        ({"sizes": {"dataset": 111, "n_test": 105}}, "n_test must leave"),
    ],
)
def test_a_bad_targets_file_names_the_key(change: dict, match: str) -> None:
    import tomllib

    data = tomllib.loads(PAPER_TARGETS.read_text())
    for k, v in change.items():
        if v is None:
            data.pop(k)
        else:
            data[k] = v
    with pytest.raises(ConfigError, match=match):
        targets_from_dict(data, "t.toml")


def test_a_missing_targets_file_is_one_clear_error(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="not found"):
        load_targets(tmp_path / "nope.toml")
    (tmp_path / "bad.toml").write_text("name = ")
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_targets(tmp_path / "bad.toml")


@settings(max_examples=50, deadline=None)
@given(
    low=st.floats(1e-6, 1e3),
    span=st.floats(1.01, 1e4),
    u=st.floats(0.0, 1.0),
    scale=st.sampled_from(["log", "linear"]),
)
def test_the_unit_cube_maps_onto_the_prior_range_and_back(
    low: float, span: float, u: float, scale: str
) -> None:
    p = Parameter(name="x", path="a.b", low=low, high=low * span, scale=scale)
    v = p.from_unit(u)
    assert low * (1 - 1e-12) <= v <= low * span * (1 + 1e-12)
    assert p.to_unit(v) == pytest.approx(u, abs=1e-9)


def test_priors_set_the_scenario_and_refuse_what_does_not_fit() -> None:
    priors = load_priors(PAPER_PRIORS)
    assert priors.model_names == ["wall", "foam"]
    base = Scenario.default()
    d = len(priors.parameters("foam"))
    values = priors.values("foam", np.full(d, 1.0))
    sc = priors.scenario(base, "foam", values)
    assert sc.tissue.albedo == "foam" and sc.tissue.bearing
    assert sc.tissue.peel.modulus is not None and sc.tissue.peel.modulus.median == 3.0e6
    assert sc.outcome.hold_depth.mean == pytest.approx(0.0035)
    # A per-axis value: the first axis's, the others in proportion.
    ratio = base.fruit.placement_std[2] / base.fruit.placement_std[0]
    assert sc.fruit.placement_std[0] == pytest.approx(0.004)
    assert sc.fruit.placement_std[2] == pytest.approx(0.004 * ratio)
    with pytest.raises(InvalidValueError, match="numbers in"):
        priors.values("foam", np.full(d, 1.5))
    bad = Priors.model_validate(
        {"parameter": [{"name": "x", "path": "tissue.nothing", "low": 1.0, "high": 2.0}]}
    )
    with pytest.raises(ConfigError, match="names no scenario value"):
        bad.scenario(base, "default", {"x": 1.5})
    with pytest.raises(Exception, match=r"parameter\[0\]\.models: each must be one of"):
        Priors.model_validate(
            {"parameter": [{"name": "x", "path": "a", "low": 1, "high": 2, "models": ["m"]}]}
        )


def test_a_scenario_factory_builds_what_scenario_builds_and_changes_nothing() -> None:
    priors = load_priors(config_dir() / "priors" / "paper.toml")
    base = Scenario.default()
    before = base.to_dict()
    rng = np.random.default_rng(3)
    for model in priors.model_names:
        build = priors.scenario_factory(base, model)
        d = len(priors.parameters(model))
        points = [rng.random(d) for _ in range(4)]
        built = []
        for u in points:  # many builds from one merged tree: each is the one-off's
            values = priors.values(model, u)
            try:
                s = build(values).to_dict()
            except ConfigError:
                continue
            assert s == priors.scenario(base, model, values).to_dict()
            built.append((s, u))
        for s, u in built:  # an earlier scenario is not changed by the later builds
            assert s == priors.scenario(base, model, priors.values(model, u)).to_dict()
    assert base.to_dict() == before


def test_the_fast_prediction_is_scikit_learns() -> None:
    rng = np.random.default_rng(0)
    x = rng.random((40, 5))
    y = np.c_[np.sin(3 * x[:, 0]) + 0.05 * rng.standard_normal(40), x[:, 1] ** 2]
    em = Emulator(x, y, ["a", "b"], restarts=0)
    q = rng.random((30, 5))
    mean, var = em.predict(q)
    for j, gp in enumerate(em._gps):
        m, s = gp.predict(q, return_std=True)
        np.testing.assert_allclose(mean[:, j], m, atol=1e-9)
        np.testing.assert_allclose(var[:, j], np.maximum(s * s - em.noise_var[j], 1e-10), atol=1e-9)


def test_history_matching_keeps_the_truth_and_rules_out_far_points() -> None:
    rng = np.random.default_rng(1)
    x = rng.random((80, 2))
    y = np.c_[0.2 + 0.6 * x[:, 0], 0.3 + 0.4 * x[:, 1] ** 2]
    em = Emulator(x, y, ["a", "b"], restarts=0)
    truth = np.array([0.3, 0.7])
    z = np.array([0.2 + 0.6 * 0.3, 0.3 + 0.4 * 0.49])
    noise = NoiseModel(
        names=["a", "b"],
        stages=["nominal", "dataset"],  # independent counts
        kinds=["count", "count"],
        obs_trials=[400, 400],
        sim_trials=[400, 400],
        split_var=[math.nan] * 2,
        dataset_var=[math.nan] * 2,
        obs_splits=1,
        sim_splits=1,
    )
    assert implausibility(em, z, noise, truth[None, :])[0] < 3.0
    assert implausibility(em, z, noise, np.array([[0.95, 0.05]]))[0] > 3.0


def test_posterior_draws_follow_the_weights_and_the_model_probabilities() -> None:
    post = Posterior(
        samples={"a": np.array([[0.1], [0.9]]), "b": np.array([[0.5]])},
        weights={"a": np.array([0.25, 0.75]), "b": np.array([1.0])},
        model_probability={"a": 0.8, "b": 0.2},
        ess={},
        populations=1,
        evaluations=1,
    )
    draws = post.draw(1000, seed=3)
    counts = {
        "a0.1": sum(1 for m, u in draws if m == "a" and u[0] == 0.1),
        "a0.9": sum(1 for m, u in draws if m == "a" and u[0] == 0.9),
        "b": sum(1 for m, _ in draws if m == "b"),
    }
    assert counts == {"a0.1": 200, "a0.9": 600, "b": 200}  # systematic: exact to one draw
    assert post.draw(10, seed=3) == post.draw(10, seed=3)


def test_a_scenario_written_as_toml_reads_back_the_same(tmp_path: Path) -> None:
    priors = load_priors(PAPER_PRIORS)
    u = np.full(len(priors.parameters("foam")), 0.3)
    sc = priors.scenario(Scenario.default(), "foam", priors.values("foam", u))
    path = tmp_path / "world.toml"
    path.write_text(to_toml(sc.to_dict(), "a header\nwith two lines"))
    assert path.read_text().startswith("# a header\n# with two lines\n")
    assert load_scenario(path).to_dict() == sc.to_dict()


def test_statistics_of_counts_outcomes_and_early_peel_failures() -> None:
    def rec(outcome: str, t: float = 3.0, entry: float | None = None) -> SimpleNamespace:
        ticks = np.arange(0.0, 5.0, 0.1)
        depth = np.zeros(len(ticks)) if entry is None else np.where(ticks >= entry, 1e-3, 0.0)
        return SimpleNamespace(
            outcome=outcome,
            success=outcome == "success",
            outcome_time=t,
            t=ticks,
            truth={"peel_depth": depth},
        )

    nominal = [rec("success"), rec("stuck_in_peel"), rec("stuck_in_peel"), rec("segment_torn")]
    stats, _, model, _ = statistics_of({"nominal": nominal}, Sizes(), 0, 1)
    assert (stats["nominal.success"], stats["nominal.stuck"], stats["nominal.torn"]) == (
        0.25,
        0.5,
        0.25,
    )
    assert model is None
    from edgecut.calibrate.simulate import _closed_loop

    loop = [rec("success"), rec("stuck_in_peel", 0.4), rec("stuck_in_peel", 2.0), rec("success")]
    assert _closed_loop(loop) == {
        "closed_loop.success": 0.5,
        "closed_loop.early_peel_failures": 0.25,
    }
    # Early by the entry that held the blade, not by when the hold was declared: a hold
    # declared at 2.0 s after an entry at 0.5 s is early; one entered at 1.5 s is not.
    loop[2] = rec("stuck_in_peel", 2.0, entry=0.5)
    loop[3] = rec("stuck_in_peel", 2.0, entry=1.5)
    assert _closed_loop(loop)["closed_loop.early_peel_failures"] == 0.5


def test_targets_from_a_store_of_recordings(tmp_path: Path) -> None:
    store = TrialStore(tmp_path / "real")
    for i in range(12):
        failed = i % 3 == 0
        r = random_record(
            240,
            seed=i,
            label="peel" if failed else "pulp",
            outcome="stuck_in_peel" if failed else "success",
        )
        store.write(i, r)
    t = targets_from_store(tmp_path / "real", n_test=3, n_folds=3, splits=4)
    obs = t.observed()
    assert obs["dataset.success"] == pytest.approx(8 / 12)
    assert t.table1 is not None and t.table1.splits == 4
    assert 0.0 <= obs["table1.validation_misclassification"] <= 1.0
    assert t.stages() == ("dataset", "table1")
    with pytest.raises(InvalidValueError, match="at least 4"):
        small = TrialStore(tmp_path / "small")
        small.write(0, random_record(240, seed=0))
        targets_from_store(tmp_path / "small")


def test_the_command_refuses_bad_input_in_one_line(tmp_path: Path) -> None:
    runner = CliRunner()
    res = runner.invoke(
        app, ["calibrate", "--targets", "a.toml", "--targets-from", "s", "--out", str(tmp_path)]
    )
    assert res.exit_code == 2 and "exclude each other" in res.output
    res = runner.invoke(app, ["calibrate", "--targets", str(tmp_path / "no.toml")])
    assert res.exit_code == 2 and "no.toml" in res.output


@pytest.mark.slow
def test_calibrate_quick_runs_end_to_end_and_resumes_to_the_same_files(tmp_path: Path) -> None:
    out = tmp_path / "cal"
    runner = CliRunner()
    res = runner.invoke(app, ["calibrate", "--quick", "--out", str(out), "--workers", "2"])
    assert res.exit_code == 0, res.output
    summary = json.loads((out / "summary.json").read_text())
    assert set(summary["model_probability"]) == {"wall", "foam"}
    assert sum(summary["model_probability"].values()) == pytest.approx(1.0)
    assert sorted(p.name for p in (out / "ensemble").iterdir()) == [
        "world-01.toml",
        "world-02.toml",
    ]
    for world in [*(out / "ensemble").iterdir(), out / "representative.toml"]:
        load_scenario(world)  # a whole, valid scenario
        header = world.read_text().split("\n[", 1)[0]
        assert "# Conditioned on: targets 'paper'" in header  # what it is conditioned on
        held = header.split("held out, predicted only: ", 1)[1].split(";", 1)[0]
        assert "closed_loop.success" in held and "dataset.success" not in held
    for name in ("dataset.success", "closed_loop.success", "table1.test_sensitivity"):
        assert (out / "figures" / f"{name}.png").stat().st_size > 1000
    assert "closed_loop.success" in summary["predictive"]
    # one segment a fruit: every design effect 1, the binomial (the quick noise study's 2
    # replicates are too few for the design check)
    for noise in summary["noise"].values():
        assert set(noise["obs_design"]) == set(noise["sim_design"]) == {1.0}
        assert set(noise["icc"]) == {0.0}
    assert summary["design_check"] == {"wall": {}, "foam": {}}
    assert summary["predictive"]["closed_loop.success"]["held_out"]
    # The held-out closed loop, simulated in every wave, is emulated over the prior and the
    # posterior; each wave after the first checks the earlier emulators out of sample.
    tail = summary["tail_probability"]["closed_loop.success"]
    assert (tail["observed_count"], tail["trials"]) == (36, 50)
    assert 0.0 <= tail["prior"] <= 1.0 and 0.0 <= tail["posterior"] <= 1.0
    assert set(summary["waves"][0]["wall"]) >= {"loo_check", "not_ruled_out"}
    second = summary["waves"][1]["wall"]
    assert {"held_out_check", "held_out_check_fitted", "inflation"} <= set(second)
    assert set(summary["waves"][0]["wall"]["cv_inflation"]) == set(summary["fitted"])
    nested = [summary["waves"][w]["wall"]["not_ruled_out"] for w in (0, 1)]
    # The waves nest: the space only shrinks, unless the second wave found the first
    # wave's emulator overconfident and widened it (its variance inflated further).
    widened = any(
        second["inflation"][n] > summary["waves"][0]["wall"]["cv_inflation"][n]
        for n in summary["fitted"]
    )
    assert nested[1] <= nested[0] + 1e-12 or widened
    posterior = (out / "posterior.csv").read_bytes()
    # Without --resume a second run refuses the folder; with it, nothing is simulated again
    # and the posterior is the same to the byte.
    res = runner.invoke(app, ["calibrate", "--quick", "--out", str(out)])
    assert res.exit_code != 0 and "--resume" in res.output
    res = runner.invoke(app, ["calibrate", "--quick", "--out", str(out), "--resume"])
    assert res.exit_code == 0, res.output
    again = json.loads((out / "summary.json").read_text())
    assert again["simulations_run_now"] == 0
    assert (out / "posterior.csv").read_bytes() == posterior
    # A resume may drop (or add) waves: the stored simulations are reused, none is rerun;
    # only the predictive of the new posterior is simulated (2 draws in --quick).
    stored = {
        p: p.read_bytes() for d in ("sims", "noise") for p in sorted((out / d).rglob("*.json"))
    }
    res = runner.invoke(
        app, ["calibrate", "--quick", "--out", str(out), "--resume", "--waves", "1"]
    )
    assert res.exit_code == 0, res.output
    assert json.loads((out / "summary.json").read_text())["simulations_run_now"] <= 2
    assert {
        p: p.read_bytes() for d in ("sims", "noise") for p in sorted((out / d).rglob("*.json"))
    } == stored
    res = runner.invoke(app, ["calibrate", "--quick", "--out", str(out), "--resume", "--seed", "5"])
    assert res.exit_code != 0 and "other" in res.output


def test_simulations_on_a_dask_cluster_are_the_local_ones(tmp_path: Path) -> None:
    """The runner gives the same stored simulations in this process and on Dask workers."""
    distributed = pytest.importorskip("distributed", reason="dask distributed is not installed")
    from edgecut.calibrate.runner import Runner
    from edgecut.calibrate.simulate import SimulationTask

    sizes = {"nominal": 2, "dataset": 6, "n_test": 2, "n_folds": 2, "closed_loop": 1}
    scenario = Scenario.default().to_dict()
    tasks = [SimulationTask(scenario, ("nominal", "dataset"), sizes, seed, 1) for seed in (0, 1)]

    def jobs(folder: Path) -> list:
        return [(folder / f"{i}.json", t, {"i": i}) for i, t in enumerate(tasks)]

    local = Runner(1, None, progress=False).run(jobs(tmp_path / "local"), "local")
    with (
        distributed.LocalCluster(
            n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None
        ) as cluster,
        distributed.Client(cluster) as client,
    ):
        remote = Runner(1, client, progress=False).run(jobs(tmp_path / "dask"), "dask")
    strip = [{k: v for k, v in r["result"].items() if k != "seconds"} for r in local]
    assert strip == [{k: v for k, v in r["result"].items() if k != "seconds"} for r in remote]
