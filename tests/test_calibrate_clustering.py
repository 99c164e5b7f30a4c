"""Segments of one fruit in a calibration: their correlation, the design effect, the tail."""

from __future__ import annotations

import math
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.stats import betabinom, binom

from edgecut.calibrate.clustering import (
    count_designs,
    count_sf,
    design_effect,
    even_clusters,
    intraclass_correlation,
    session_clusters,
)
from edgecut.calibrate.noise import NoiseModel, noise_model
from edgecut.calibrate.tail import count_tail
from edgecut.calibrate.targets import targets_from_dict
from edgecut.exceptions import ConfigError, InvalidValueError

NAN = math.nan


def clustered_stage(rng: np.random.Generator, fruits: int, per_fruit: int, p: float, rho: float):
    """Binary outcomes of ``fruits`` fruits of ``per_fruit`` segments, each fruit's rate a
    beta draw of mean ``p`` whose outcomes correlate by exactly ``rho``."""
    s = 1.0 / rho - 1.0
    rates = rng.beta(p * s, (1.0 - p) * s, size=fruits)
    return (rng.random((fruits, per_fruit)) < rates[:, None]).ravel().tolist()


def test_clusters_of_a_session_and_of_a_papers_fruit_count() -> None:
    assert session_clusters(50, 4) == [4] * 12 + [2]
    assert session_clusters(10, 1) == [1] * 10
    assert even_clusters(50, 12) == [5, 5] + [4] * 10
    assert sum(even_clusters(111, 28)) == 111
    with pytest.raises(InvalidValueError, match="fruits must be <="):
        even_clusters(10, 11)
    with pytest.raises(InvalidValueError, match="per_fruit must be an int >= 1"):
        session_clusters(10, 0)


def test_the_design_effect_of_equal_fruits_is_kishs() -> None:
    assert design_effect([4] * 12, 0.3) == pytest.approx(1 + 3 * 0.3)
    assert design_effect([1] * 50, 0.9) == 1.0  # one segment a fruit: binomial
    assert design_effect([4] * 12, 0.0) == 1.0
    # unequal fruits weigh by the sum of squares: 5, 5 and ten of 4 in 50 trials
    assert design_effect(even_clusters(50, 12), 0.2) == pytest.approx(
        1 + ((2 * 25 + 10 * 16) / 50 - 1) * 0.2
    )
    with pytest.raises(InvalidValueError, match="icc must be in"):
        design_effect([4], 1.5)


def test_the_intraclass_correlation_recovers_a_known_one() -> None:
    rng = np.random.default_rng(3)
    for rho in (0.1, 0.4):
        stages = [clustered_stage(rng, 13, 4, p, rho) for p in rng.uniform(0.3, 0.7, 60)]
        assert intraclass_correlation(stages, 4) == pytest.approx(rho, abs=0.06)


def test_independent_segments_have_almost_no_correlation() -> None:
    rng = np.random.default_rng(4)
    stages = [(rng.random(52) < 0.5).tolist() for _ in range(60)]
    assert intraclass_correlation(stages, 4) < 0.05
    assert intraclass_correlation(stages, 1) == 0.0  # no fruit shares a segment
    assert intraclass_correlation([[True] * 8, [False] * 8], 4) == 0.0  # no spread within


def test_a_stages_mean_is_not_read_as_correlation() -> None:
    # Replicates at different rates, independent within: centred per stage, still ~0.
    rng = np.random.default_rng(5)
    stages = [(rng.random(48) < p).tolist() for p in np.linspace(0.05, 0.95, 40)]
    assert intraclass_correlation(stages, 4) < 0.05


@settings(max_examples=40, deadline=None)
@given(
    n=st.integers(2, 60),
    p=st.floats(0.0, 1.0),
    design=st.floats(1.0, 8.0),
)
def test_the_clustered_tail_is_a_falling_probability(n: int, p: float, design: float) -> None:
    design = min(design, float(n))
    sf = np.array([float(count_sf(k, n, np.array([p]), design)[0]) for k in range(n + 1)])
    assert np.all((sf >= -1e-12) & (sf <= 1 + 1e-12))
    assert sf[0] == pytest.approx(1.0)
    assert np.all(np.diff(sf) <= 1e-9)


def test_the_clustered_tail_has_the_design_effects_variance() -> None:
    n, p, design = 50, 0.5, 2.2
    assert count_sf(36, n, np.array([p]))[0] == pytest.approx(binom.sf(35, n, p))
    rho = (design - 1) / (n - 1)
    s = 1 / rho - 1
    assert betabinom.var(n, p * s, (1 - p) * s) == pytest.approx(design * n * p * (1 - p))
    # a far count is likelier among alike segments
    assert count_sf(36, n, np.array([p]), design)[0] > 3 * binom.sf(35, n, p)
    with pytest.raises(InvalidValueError, match="design must be in"):
        count_sf(3, 5, np.array([0.5]), 6.0)


def test_count_tail_widens_with_either_sides_design() -> None:
    mean, var = np.array([0.5]), np.array([0.001])
    plain = count_tail(mean, var, 50, 36, 50)[0]
    assert count_tail(mean, var, 50, 36, 50, obs_design=1.0, sim_design=1.0)[0] == plain
    assert count_tail(mean, var, 50, 36, 50, obs_design=2.0)[0] > plain
    assert count_tail(mean, var, 50, 36, 50, sim_design=2.0)[0] > plain


def paper_targets(fruits: dict | None = None):
    data = {
        "sizes": {"nominal": 10, "dataset": 20, "n_test": 4, "n_folds": 4, "closed_loop": 12},
        "nominal": {"success": 2, "stuck": 7},
        "dataset": {"success": 10},
    }
    if fruits is not None:
        data["fruits"] = fruits
    return targets_from_dict(data)


def replicate(rng: np.random.Generator, per_fruit: int, rho: float) -> dict:
    nominal = clustered_stage(rng, 3, per_fruit, 0.5, rho)[:10]
    dataset = clustered_stage(rng, 5, per_fruit, 0.5, rho)[:20]
    outcomes = {
        "nominal": ["success" if y else "stuck_in_peel" for y in nominal],
        "dataset": ["success" if y else "stuck_in_peel" for y in dataset],
    }
    stats = {
        "nominal.success": float(np.mean(nominal)),
        "nominal.stuck": 1 - float(np.mean(nominal)),
        "dataset.success": float(np.mean(dataset)),
    }
    return {
        "meta": {"model": "m"},
        "result": {"statistics": stats, "split_var": {}, "outcomes": outcomes},
    }


def test_the_noise_model_of_one_segment_a_fruit_is_binomial() -> None:
    rng = np.random.default_rng(6)
    reps = [replicate(rng, 4, 0.5) for _ in range(30)]
    fitted = ["nominal.success", "dataset.success"]
    sizes = {"nominal": 10, "dataset": 20, "n_test": 4, "n_folds": 4, "closed_loop": 12}
    plain = noise_model(reps, fitted, paper_targets(), sizes, SimpleNamespace(splits=1))
    assert plain.design("obs", 0) == plain.design("sim", 1) == 1.0
    session = noise_model(
        reps, fitted, paper_targets(), sizes, SimpleNamespace(splits=1), per_fruit=4
    )
    assert all(0.3 < r < 0.7 for r in session.icc)
    mean = np.array([[0.5, 0.5]])
    # each side's binomial variance times its design effect
    expect = [
        0.25 / 10 * session.design("obs", j) + 0.25 / 10 * session.design("sim", j)
        if j == 0
        else 0.25 / 20 * (session.design("obs", j) + session.design("sim", j))
        for j in range(2)
    ]
    assert session.variance(mean)[0] == pytest.approx(expect)
    assert np.all(session.variance(mean) > plain.variance(mean))


def test_the_observed_fruits_of_a_targets_file_set_its_design() -> None:
    rng = np.random.default_rng(7)
    reps = [replicate(rng, 4, 0.5) for _ in range(30)]
    sizes = {"nominal": 10, "dataset": 20, "n_test": 4, "n_folds": 4, "closed_loop": 12}
    same = count_designs(reps, ["dataset.success"], paper_targets(), sizes, 4)
    one = count_designs(reps, ["dataset.success"], paper_targets({"dataset": 20}), sizes, 4)
    whole = count_designs(reps, ["dataset.success"], paper_targets({"dataset": 2}), sizes, 4)
    rho, obs, sim = same["dataset.success"]
    assert obs == sim == pytest.approx(1 + 3 * rho)
    assert one["dataset.success"][1] == 1.0  # 20 fruits of one segment each
    assert whole["dataset.success"][1] == pytest.approx(1 + 9 * rho)  # 2 fruits of 10


def test_a_targets_file_refuses_more_fruits_than_trials() -> None:
    with pytest.raises(ConfigError, match="fruits.nominal"):
        paper_targets({"nominal": 11})
    assert "fruits" not in paper_targets().to_dict()
    assert paper_targets({"closed_loop": 3}).to_dict()["fruits"] == {"closed_loop": 3}


def test_a_noise_model_refuses_a_design_under_one() -> None:
    with pytest.raises(InvalidValueError, match="design effect"):
        NoiseModel(["a"], ["nominal"], ["count"], [10], [10], [NAN], [NAN], 1, 1, obs_design=[0.5])
    with pytest.raises(InvalidValueError, match="one entry per statistic"):
        NoiseModel(["a"], ["nominal"], ["count"], [10], [10], [NAN], [NAN], 1, 1, icc=[0.1, 0.2])


def test_a_resume_ignores_observed_fruits_that_enter_no_design() -> None:
    from edgecut.calibrate.run import _without_waves

    stored = {"scenario": {"fruit": {}}, "priors": {"models": {"a": {"scenario": {}}}}}
    stored |= {"targets": {"name": "t"}, "settings": {"waves": 2}}
    new = {**stored, "targets": {"name": "t", "fruits": {"closed_loop": 12}}}
    assert _without_waves(stored) == _without_waves(new)  # one segment a fruit
    sessions = {**new, "scenario": {"fruit": {"segments_per_fruit": 4}}}
    assert _without_waves({**stored, "scenario": sessions["scenario"]}) != _without_waves(sessions)
    model = {"models": {"a": {"scenario": {"fruit": {"segments_per_fruit": 4}}}}}
    assert _without_waves({**stored, "priors": model}) != _without_waves({**new, "priors": model})


def test_a_worlds_header_says_what_it_is_conditioned_on() -> None:
    from edgecut.calibrate.ensemble import conditioning
    from edgecut.calibrate.priors import load_priors
    from edgecut.config import load_scenario, with_segments_per_fruit

    targets = targets_from_dict(
        {
            "name": "t",
            "source": "a paper",
            "nominal": {"success": 2, "stuck": 7},
            "dataset": {"success": 55},
        }
    )
    root = Path(__file__).resolve().parents[1]
    priors = load_priors(root / "configs/priors/paper.toml")
    base = load_scenario(root / "configs/calibrated/base.toml")
    text = conditioning(targets, ["nominal.success", "dataset.success"], priors, base)
    assert "targets 't' (a paper)" in text and "fitted: nominal.success, dataset.success" in text
    assert "held out, predicted only: nominal.stuck" in text and "one fruit a trial" in text
    sessions = conditioning(targets, [], priors, with_segments_per_fruit(base, 4))
    assert "4 segments of each fruit in turn" in sessions


def test_the_design_check_passes_the_right_design_and_fails_the_binomial() -> None:
    from edgecut.calibrate.clustering import design_check

    rng = np.random.default_rng(8)
    sizes = {"nominal": 10, "dataset": 200, "n_test": 4, "n_folds": 4, "closed_loop": 12}
    reps = []
    for _ in range(60):
        y = clustered_stage(rng, 50, 4, 0.5, 0.5)
        stats = {"dataset.success": float(np.mean(y))}
        outcomes = {"dataset": ["success" if v else "stuck_in_peel" for v in y]}
        reps.append({"result": {"statistics": stats, "outcomes": outcomes}})
    targets = targets_from_dict(
        {"sizes": {"dataset": 200, "n_test": 4, "n_folds": 4}, "dataset": {"success": 100}}
    )
    designs = count_designs(reps, ["dataset.success"], targets, sizes, 4)
    check = design_check(reps, ["dataset.success"], sizes, designs)["dataset.success"]
    assert check["design_effect"] == pytest.approx(2.5, abs=0.3)  # 1 + 3 * 0.5
    assert check["inside"] and not check["binomial_inside"]
    assert check["binomial_ratio"] > check["interval95"][1]
    for r in reps:  # a count no replicate reached has no spread to check
        r["result"]["statistics"]["nominal.torn"] = 0.0
    assert "nominal.torn" not in design_check(reps, ["nominal.torn"], sizes, {})
