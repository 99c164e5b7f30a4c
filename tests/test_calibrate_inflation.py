"""The emulators' variance corrected out of sample: a heteroscedastic binomial simulator
whose next wave looks where the first wave's emulator is overconfident, the inflation
that the held-out wave asks, and the waves rebuilt from stored simulations."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from edgecut.calibrate.emulate import Emulator
from edgecut.calibrate.history import _stored_points, advance, rebuild_waves
from edgecut.calibrate.inflation import (
    MAX_INFLATION,
    cv_inflation,
    holdout_inflation,
    variance_factor,
)
from edgecut.exceptions import EdgecutError, InvalidValueError

N_TRIALS = 20


def _p(x: np.ndarray) -> np.ndarray:
    """The known success probability: flat over most of the cube, a steep ridge near x0 = 0.8."""
    return 0.15 + 0.7 / (1.0 + np.exp(-(x[:, 0] - 0.8) / 0.03)) * (0.5 + 0.5 * x[:, 1])


def _simulate(x: np.ndarray, seed: int) -> np.ndarray:
    """A count of ``N_TRIALS`` binomial trials: its noise p (1 - p) / n varies over the cube."""
    rng = np.random.default_rng(seed)
    return (rng.binomial(N_TRIALS, _p(x)) / N_TRIALS)[:, None]


def _waves() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Wave 1: 30 points over the square; waves 2 and 3: 100 points each near the ridge."""
    rng = np.random.default_rng(1)
    x1 = rng.random((30, 2))
    x2 = np.c_[0.7 + 0.2 * rng.random(100), rng.random(100)]
    x3 = np.c_[0.7 + 0.2 * rng.random(100), rng.random(100)]
    return x1, _simulate(x1, 11), x2, _simulate(x2, 12), x3, _simulate(x3, 13)


def test_the_first_waves_emulator_is_overconfident_where_the_next_wave_looks() -> None:
    x1, y1, x2, y2, x3, y3 = _waves()
    em = Emulator(x1, y1, ["a"], restarts=1)
    assert em.loo_check()["a"]["within_2"] >= 0.9  # in sample it looks honest
    raw = em.holdout_check(x3, y3)["a"]
    assert raw["within_2"] < 0.85 and raw["mean_z2"] > 1.8  # out of sample it is not
    factor = holdout_inflation(em, x2, y2)
    assert factor.shape == (1,) and factor[0] > 2.0
    # Estimated on wave 2, checked on wave 3 (neither trained it): near the nominal 95 %.
    mended = em.inflated(factor).holdout_check(x3, y3)["a"]
    assert mended["within_2"] >= 0.9 and 0.5 < mended["mean_z2"] < 1.5
    # Before any new wave, cross-validation with refitted hyperparameters sees it too.
    cv = cv_inflation(x1, y1, ["a"], folds=4, seed=0, restarts=0)
    assert cv[0] > 1.5
    better = em.inflated(cv).holdout_check(x3, y3)["a"]
    assert better["within_2"] > raw["within_2"] + 0.05 and better["mean_z2"] < raw["mean_z2"]
    # The factor is the one that brings wave 2's mean squared error to 1, exactly.
    assert em.inflated(factor).holdout_check(x2, y2)["a"]["mean_z2"] == pytest.approx(1.0)


def test_inflation_scales_only_the_latent_variance_and_never_shrinks_it() -> None:
    x1, y1, *_ = _waves()
    em = Emulator(x1, y1, ["a"], restarts=0)
    x = np.random.default_rng(5).random((7, 2))
    mean, var = em.predict(x)
    big = em.inflated([4.0])
    mean4, var4 = big.predict(x)
    np.testing.assert_array_equal(mean4, mean)
    np.testing.assert_allclose(var4, 4.0 * var, rtol=1e-12)
    np.testing.assert_array_equal(big.noise_var, em.noise_var)
    assert em.inflation.tolist() == [1.0] and big.inflation.tolist() == [4.0]
    # Factors replace, not compound; the fitted emulator is untouched.
    np.testing.assert_allclose(big.inflated([2.0]).predict(x)[1], 2.0 * var, rtol=1e-12)
    # An emulator already honest (or underconfident) on new points keeps its variance.
    assert holdout_inflation(em, x, mean)[0] == 1.0
    # A hopeless one is capped.
    assert holdout_inflation(em, x, mean + 1e6)[0] == MAX_INFLATION


def test_bad_factors_and_shapes_are_refused() -> None:
    x1, y1, *_ = _waves()
    em = Emulator(np.c_[x1], np.c_[y1, y1], ["a", "b"], restarts=0)
    with pytest.raises(InvalidValueError, match=r"factor must be 2 finite numbers >= 1"):
        em.inflated([1.0])
    with pytest.raises(InvalidValueError, match=r"factor must be 2 finite numbers >= 1.*0\.5"):
        em.inflated([1.0, 0.5])
    with pytest.raises(InvalidValueError, match="factor must be 2 finite numbers"):
        em.inflated([1.0, np.nan])
    with pytest.raises(InvalidValueError, match=r"x_new must be \(m, 2\) and y_new \(m, 2\)"):
        holdout_inflation(em, x1[:3], y1[:3])


def test_statistics_without_an_emulator_or_values_keep_a_factor_of_one() -> None:
    x1, y1, x2, y2, *_ = _waves()
    y = np.c_[y1, np.full(len(y1), np.nan)]
    em = Emulator(x1, y, ["a", "b"], restarts=0)
    assert em.emulated.tolist() == [True, False]
    f = holdout_inflation(em, x2, np.c_[np.full(len(y2), np.nan), y2])
    np.testing.assert_array_equal(f, [1.0, 1.0])


def _sims(x: np.ndarray, y: np.ndarray, wave: int) -> list[dict]:
    return [
        {"meta": {"wave": wave, "u": u.tolist()}, "result": {"statistics": {"a": float(v[0])}}}
        for u, v in zip(x, y, strict=True)
    ]


def test_advance_corrects_the_last_emulator_and_carries_its_factor() -> None:
    x1, y1, x2, y2, *_ = _waves()
    x2, y2 = x2[:40], y2[:40]
    ems: list[Emulator] = []
    first = advance(ems, x1, y1, np.ones(30, bool), ["a"], seed=1, restarts=0)
    assert set(first) == {"loo_check", "cv_inflation"}
    assert ems[0].inflation.tolist() == [first["cv_inflation"]["a"]]
    want = cv_inflation(x1, y1, ["a"], folds=4, seed=1, restarts=0)
    assert ems[0].inflation.tolist() == want.tolist()
    x, y = np.r_[x1, x2], np.r_[y1, y2]
    new = np.arange(70) >= 30
    second = advance(ems, x, y, new, ["a"], seed=2, restarts=0)
    f = second["inflation"]["a"]
    assert f > 1.0 and ems[0].inflation.tolist() == [f]
    assert ems[1].inflation.tolist() == [second["cv_inflation"]["a"]]
    # The check as the waves used the first emulator: with its cross-validation's factor.
    used = Emulator(x1, y1, ["a"], seed=1, restarts=0).inflated(want)
    assert second["held_out_check"] == used.holdout_check(x2, y2)
    # Without inflation: the method before, every emulator at its fitted variance.
    plain: list[Emulator] = []
    advance(plain, x1, y1, np.ones(30, bool), ["a"], seed=1, restarts=0, inflate=False)
    out = advance(plain, x, y, new, ["a"], seed=2, restarts=0, inflate=False)
    assert "inflation" not in out and "cv_inflation" not in out
    assert [e.inflation.tolist() for e in plain] == [[1.0], [1.0]]
    assert out["held_out_check"] == out["held_out_check_fitted"]
    with pytest.raises(EdgecutError, match=r"new must mark this wave's rows of x \(70"):
        advance(plain, x, y, np.zeros(70, bool), ["a"], seed=3, restarts=0)


def test_rebuild_waves_is_the_waves_as_history_matching_fits_them() -> None:
    x1, y1, x2, y2, x3, y3 = _waves()
    x1, y1, x2, y2, x3, y3 = x1[:20], y1[:20], x2[:20], y2[:20], x3[:20], y3[:20]
    sims = _sims(x1, y1, 1) + _sims(x2, y2, 2) + _sims(x3, y3, 3)
    ems, rows = rebuild_waves(sims, ["a"], seed=10, restarts=0, folds=2)
    assert len(ems) == 3 and len(rows) == 3 and "held_out_check" not in rows[0]
    # Wave w's emulator: fitted on the waves up to w with the seed 10 + w.
    xs = np.random.default_rng(8).random((5, 2))
    last = Emulator(np.r_[x1, x2, x3], np.r_[y1, y2, y3], ["a"], seed=13, restarts=0)
    np.testing.assert_allclose(
        ems[2].predict(xs)[1], last.inflated(ems[2].inflation).predict(xs)[1]
    )
    # Wave 2 corrects the first emulator, wave 3 the second; the last keeps its
    # cross-validation's factor.
    assert ems[0].inflation.tolist() == [rows[1]["inflation"]["a"]]
    assert ems[1].inflation.tolist() == [rows[2]["inflation"]["a"]]
    assert ems[2].inflation.tolist() == [rows[2]["cv_inflation"]["a"]]
    plain, _ = rebuild_waves(sims, ["a"], seed=10, restarts=0, inflate=False)
    assert [e.inflation.tolist() for e in plain] == [[1.0]] * 3
    with pytest.raises(EdgecutError, match="needs stored simulations"):
        rebuild_waves([], ["a"], seed=0, restarts=0)
    with pytest.raises(EdgecutError, match="meta.wave"):
        rebuild_waves([{"meta": {"u": [0.1, 0.2]}, "result": {}}], ["a"], seed=0, restarts=0)


def test_a_resume_keeps_a_waves_stored_points_and_draws_the_rest(tmp_path: Path) -> None:
    planned = [np.full(2, 0.1), np.full(2, 0.2), np.full(2, 0.3)]
    stored = {"meta": {"model": "m", "wave": 2, "u": [0.9, 0.8], "seed": 0}, "result": {}}
    (tmp_path / "w2-0001.json").write_text(json.dumps(stored))
    out = _stored_points(tmp_path, 2, planned)
    assert [p.tolist() for p in out] == [[0.1, 0.1], [0.9, 0.8], [0.3, 0.3]]
    assert [p.tolist() for p in _stored_points(tmp_path, 3, planned)] == [
        p.tolist() for p in planned
    ]


def test_the_held_out_counts_emulator_is_corrected_by_its_last_wave() -> None:
    from edgecut.calibrate.tail import held_out_emulators

    x1, y1, x2, y2, *_ = _waves()
    sims = {"m": _sims(x1, y1, 1) + _sims(x2, y2, 2)}
    em = held_out_emulators(sims, ["a"], seed=0, restarts=0)["m"]
    earlier = Emulator(x1, y1, ["a"], seed=500, restarts=0)
    want = holdout_inflation(earlier, x2, y2)
    assert want[0] > 1.0
    np.testing.assert_allclose(em.inflation, want, rtol=1e-12)
    plain = held_out_emulators(sims, ["a"], seed=0, restarts=0, inflate=False)["m"]
    assert plain.inflation.tolist() == [1.0]
    np.testing.assert_allclose(plain.predict(x2)[1] * want[0], em.predict(x2)[1], rtol=1e-12)
    one_wave = held_out_emulators({"m": _sims(x1, y1, 1)}, ["a"], seed=0, restarts=0)["m"]
    assert one_wave.inflation.tolist() == [1.0]


def test_the_variance_factor_brings_the_mean_square_to_one_and_refuses_bad_input() -> None:
    rng = np.random.default_rng(0)
    var, white = rng.uniform(0.5, 2.0, 50), np.full(50, 0.1)
    e2 = 9.0 * (var + white) * rng.chisquare(1, 50)
    c = variance_factor(e2, var, white)
    assert np.mean(e2 / (c * var + white)) == pytest.approx(1.0, rel=1e-8)
    assert variance_factor(0.1 * e2 / 9.0, var, white) == 1.0  # already honest: kept
    assert variance_factor(np.array([]), np.array([]), np.array([])) == 1.0
    assert variance_factor(np.array([1e20]), np.array([1e-10]), np.array([0.0])) == MAX_INFLATION
    with pytest.raises(InvalidValueError, match="e2, var and white must be of one length"):
        variance_factor(e2, var[:3], white)
    with pytest.raises(InvalidValueError, match="finite and >= 0"):
        variance_factor(-e2, var, white)


def test_cross_validation_refits_each_fold_and_refuses_bad_folds() -> None:
    x1, y1, *_ = _waves()
    f = cv_inflation(x1, y1, ["a"], folds=3, seed=2, restarts=0)
    # By hand: each third predicted by an emulator fitted on the other two.
    e2, var, white = [], [], []
    for k in range(3):
        test = np.arange(30) % 3 == k
        em = Emulator(x1[~test], y1[~test], ["a"], seed=2, restarts=0)
        mean, v = em.predict(x1[test])
        e2.append((y1[test, 0] - mean[:, 0]) ** 2)
        var.append(v[:, 0])
        white.append(np.full(int(test.sum()), em.noise_var[0]))
    want = variance_factor(np.concatenate(e2), np.concatenate(var), np.concatenate(white))
    assert f.tolist() == [want]
    with pytest.raises(InvalidValueError, match=r"folds must be in \[2, 30\]"):
        cv_inflation(x1, y1, ["a"], folds=1)
    with pytest.raises(InvalidValueError, match=r"x must be \(n, d\) and y \(n, 2\)"):
        cv_inflation(x1, y1, ["a", "b"])
