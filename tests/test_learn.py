"""Augmented random search: the step on a known problem, the statistics, ``edgecut learn``."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from typer.testing import CliRunner

from edgecut.cli import app
from edgecut.control import OBSERVATION_NAMES, LinearPolicy, load_policy
from edgecut.exceptions import InvalidValueError, ShapeError
from edgecut.learn import AugmentedRandomSearch, LearnSettings, RunningStats, train_policy
from edgecut.learn.scoop import renormalised

N = len(OBSERVATION_NAMES)
WORLD = Path(__file__).resolve().parents[1] / "configs" / "calibrated" / "world-01.toml"


def test_ars_climbs_a_quadratic_to_its_top() -> None:
    target = np.array([1.0, -2.0, 0.5, 3.0])

    def reward(theta: np.ndarray) -> float:
        return -float(np.sum((theta - target) ** 2))

    ars = AugmentedRandomSearch(
        np.zeros(4), directions=8, top=4, step_size=0.05, noise=0.05, seed=1
    )
    start = reward(ars.theta)
    for _ in range(300):
        plus, minus = ars.candidates(ars.ask())
        ars.tell([reward(t) for t in plus], [reward(t) for t in minus])
    assert reward(ars.theta) > 1e-3 * start
    assert np.max(np.abs(ars.theta - target)) < 0.1
    assert ars.iteration == 300


def test_ars_is_its_seed_and_a_tie_takes_no_step() -> None:
    a = AugmentedRandomSearch(np.zeros(3), directions=4, seed=5)
    b = AugmentedRandomSearch(np.zeros(3), directions=4, seed=5)
    assert a.ask().tobytes() == b.ask().tobytes()
    assert (
        a.ask().tobytes()
        != AugmentedRandomSearch(np.zeros(3), directions=4, seed=6).ask().tobytes()
    )
    assert a.tell(np.ones(4), np.ones(4)).tolist() == [0.0, 0.0, 0.0]
    assert a.iteration == 1


def test_bad_ars_arguments_are_refused() -> None:
    with pytest.raises(InvalidValueError, match=r"directions must be an int >= 1; got 0"):
        AugmentedRandomSearch(np.zeros(2), directions=0)
    with pytest.raises(InvalidValueError, match=r"top must be at most directions=2; got 3"):
        AugmentedRandomSearch(np.zeros(2), directions=2, top=3)
    with pytest.raises(InvalidValueError, match=r"step_size must be a finite number > 0"):
        AugmentedRandomSearch(np.zeros(2), step_size=0.0)
    with pytest.raises(InvalidValueError, match=r"theta must be finite"):
        AugmentedRandomSearch([np.nan])
    with pytest.raises(ShapeError, match=r"theta must be a non-empty vector"):
        AugmentedRandomSearch(np.zeros((2, 2)))
    ars = AugmentedRandomSearch(np.zeros(2), directions=2)
    with pytest.raises(InvalidValueError, match=r"call ask\(\) first"):
        ars.tell([0, 0], [0, 0])
    ars.ask()
    with pytest.raises(ShapeError, match=r"plus must have shape \(2,\); got \(3,\)"):
        ars.tell([0, 0, 0], [0, 0])
    with pytest.raises(InvalidValueError, match=r"minus must be finite"):
        ars.tell([0, 0], [0, np.inf])
    with pytest.raises(ShapeError, match=r"states must have shape \(n, 3\)"):
        RunningStats(3).update(np.zeros((2, 2)))
    with pytest.raises(InvalidValueError, match=r"iterations must be an int >= 1"):
        LearnSettings(iterations=0)
    with pytest.raises(InvalidValueError, match=r"init must be 'paper' or 'zero'"):
        LearnSettings(init="random")
    with pytest.raises(InvalidValueError, match=r"worlds: expected at least one world"):
        train_policy([], "unused")


@settings(max_examples=50, deadline=None)
@given(st.lists(arrays(np.float64, (3, 2), elements=st.floats(-1e3, 1e3)), min_size=1, max_size=6))
def test_running_statistics_are_the_whole_batchs(batches: list[np.ndarray]) -> None:
    stats = RunningStats(2)
    for b in batches:
        stats.update(b)
    whole = np.concatenate(batches)
    assert stats.count == len(whole)
    np.testing.assert_allclose(stats.mean, whole.mean(axis=0), atol=1e-9)
    np.testing.assert_allclose(stats.std(floor=0.0), whole.std(axis=0), atol=1e-6)


@settings(max_examples=100, deadline=None)
@given(
    obs=arrays(np.float64, N, elements=st.floats(-1.0, 1.0)),
    mean=arrays(np.float64, N, elements=st.floats(-0.5, 0.5)),
    std=arrays(np.float64, N, elements=st.floats(0.5, 2.0)),
)
def test_a_new_normalisation_keeps_the_policys_action(
    obs: np.ndarray, mean: np.ndarray, std: np.ndarray
) -> None:
    policy = LinearPolicy.paper()
    again = policy.with_parameters(renormalised(policy, mean, std), mean, std)
    assert again(obs) == pytest.approx(policy(obs), abs=1e-12)


def _learn(out: Path, workers: int) -> dict:
    result = CliRunner().invoke(
        app,
        [
            "learn",
            "--worlds",
            str(WORLD),
            "--iterations",
            "1",
            "--directions",
            "2",
            "--episodes",
            "2",
            "--eval-episodes",
            "2",
            "--eval-every",
            "1",
            "--quick",
            "--seed",
            "3",
            "--workers",
            str(workers),
            "--out",
            str(out),
        ],
    )
    assert result.exit_code == 0, result.output
    assert f"wrote {out / 'policy.json'}" in result.output
    return json.loads((out / "log.json").read_text())


def test_edgecut_learn_quick_is_the_same_on_one_worker_and_two(tmp_path: Path) -> None:
    one = _learn(tmp_path / "one", 1)
    shutil.copytree(tmp_path / "one" / "worlds", tmp_path / "two" / "worlds")  # reused
    two = _learn(tmp_path / "two", 2)
    a, b = (
        load_policy(tmp_path / "one" / "policy.json"),
        load_policy(tmp_path / "two" / "policy.json"),
    )
    assert a.parameters.tobytes() == b.parameters.tobytes()
    assert a.mean.tobytes() == b.mean.tobytes() and a.std.tobytes() == b.std.tobytes()

    def curve(log: dict) -> list[dict]:
        return [{k: v for k, v in e.items() if k != "seconds"} for e in log["curve"]]

    assert curve(one) == curve(two)
    assert [e["iteration"] for e in one["curve"]] == [0, 1]
    # the pilot (2 directions x 2 fruits), 2 held out, then 2 x 2 x 2 and 2 held out
    assert one["curve"][-1]["episodes"] == 2 * 2 + 2 + (2 * 2 * 2 + 2)
    assert all("eval" in e for e in one["curve"])
    assert a.provenance["worlds"] == ["world-01"] and a.provenance["workers"] == 1
    assert a.provenance["command"] == (
        f"edgecut learn --worlds {WORLD} --iterations 1 --directions 2 --episodes 2 "
        "--step-size 0.02 --noise 0.05 --eval-episodes 2 --eval-every 1 --init paper --seed 3 "
        "--quick"
    )


def test_importing_the_learner_loads_neither_torch_nor_gymnasium() -> None:
    code = (
        "import sys, edgecut.learn, edgecut.control; "
        "print(sorted({m.split('.')[0] for m in sys.modules} & "
        "{'torch', 'stable_baselines3', 'gymnasium'}))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
