"""Tests of edgecut.medium: dataset, feature maps, classifier, filters, evaluation."""

from __future__ import annotations

import json
import math
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import minimize
from sklearn.base import clone
from sklearn.calibration import calibration_curve
from sklearn.linear_model import LogisticRegression
from sklearn.metrics import brier_score_loss, log_loss, roc_auc_score
from sklearn.model_selection import GroupKFold, cross_val_score
from sklearn.preprocessing import StandardScaler

import edgecut
from edgecut.exceptions import (
    InvalidValueError,
    ModelFileError,
    NotFittedError,
    ShapeError,
    StateError,
    UnknownNameError,
)
from edgecut.medium import (
    FORMAT_VERSION,
    Confusion,
    HMMFilter,
    LogOddsFilter,
    MediumClassifier,
    PassThroughFilter,
    SnapshotDataset,
    compute_metrics,
    detection_latency,
    evaluate,
    grouped_kfold,
    make_feature_map,
    make_filter,
    paper_protocol,
    select_C,
    trial_beliefs,
    window_rows,
)

T, J = 24, 7
PEEL_SHIFT = np.array([1.0, -0.6, 0.8, 0.0, 0.0, 0.3, 0.0])  # N·m, the peel class's offset


def make_dataset(n: int = 100, seed: int = 0, *, missing: bool = True) -> SnapshotDataset:
    """Two Gaussian classes: pulp ~ N(trend, 1), peel ~ N(trend + PEEL_SHIFT, 1)."""
    rng = np.random.default_rng(seed)
    labels = np.array(["peel" if i % 2 else "pulp" for i in range(n)])
    trend = np.linspace(0.0, 3.0, T)[:, None] * np.linspace(1.0, 0.2, J)[None, :]
    peel = (labels == "peel")[:, None, None]
    snaps = trend[None] + peel * PEEL_SHIFT + rng.normal(0.0, 1.0, (n, T, J))
    # ground truth: air at snapshot 0; peel trials enter the peel at snapshot 6 + i % 10
    k = np.arange(T)[None, :]
    entry = 6 + (np.arange(n) % 10)[:, None]
    truth = np.where(peel[:, :, 0] & (k >= entry), 2, 1)
    truth[:, 0] = 0
    if missing:  # two peel trials ended early
        snaps[1, 20:] = np.nan
        snaps[3, 15:] = np.nan
        truth[1, 20:] = -1
        truth[3, 15:] = -1
    outcomes = np.where(labels == "peel", "stuck_in_peel", "success")
    return SnapshotDataset(snaps, labels, np.arange(n) + 500, truth=truth, outcomes=outcomes)


@pytest.fixture(scope="module")
def ds() -> SnapshotDataset:
    return make_dataset()


@pytest.fixture(scope="module")
def fitted(ds: SnapshotDataset) -> dict[str, MediumClassifier]:
    return {
        "paper": MediumClassifier("paper", C=0.5).fit_dataset(ds),
        "residual": MediumClassifier("residual").fit_dataset(ds),
        "window": MediumClassifier("window", feature_params={"k": 2}).fit_dataset(ds),
    }


# ----------------------------------------------------------------------- dataset


def test_dataset_copies_and_is_read_only() -> None:
    snaps = np.zeros((2, T, J))
    d = SnapshotDataset(snaps, np.array(["peel", "pulp"]), np.array([1, 2]))
    snaps[0, 0, 0] = 99.0
    assert d.snapshots[0, 0, 0] == 0.0
    with pytest.raises(ValueError, match="read-only"):
        d.snapshots[0, 0, 0] = 1.0
    assert (d.n_trials, d.n_snapshots, d.n_joints) == (2, T, J)


def test_dataset_refuses_bad_input() -> None:
    good = np.zeros((2, T, J))
    labels, ids = np.array(["peel", "pulp"]), np.array([1, 2])
    bad = good.copy()
    bad[1, 3, 2] = np.inf
    with pytest.raises(InvalidValueError, match="Inf"):
        SnapshotDataset(bad, labels, ids)
    bad = good.copy()
    bad[1, 3, 2] = np.nan
    with pytest.raises(InvalidValueError, match="NaN in only some joints"):
        SnapshotDataset(bad, labels, ids)
    with pytest.raises(InvalidValueError, match="'peel' or 'pulp'"):
        SnapshotDataset(good, np.array(["peel", "rind"]), ids)
    with pytest.raises(InvalidValueError, match="unique"):
        SnapshotDataset(good, labels, np.array([3, 3]))
    with pytest.raises(ShapeError, match="labels must have shape"):
        SnapshotDataset(good, np.array(["peel"]), ids)
    with pytest.raises(InvalidValueError, match="truth codes"):
        SnapshotDataset(good, labels, ids, truth=np.full((2, T), 5))


def test_to_xy_drops_missing_rows_and_labels_every_snapshot(ds: SnapshotDataset) -> None:
    X, y, groups, t = ds.to_xy("paper")
    assert X.shape == (100 * T - 4 - 9, J + 1)
    assert np.all(np.isfinite(X))
    np.testing.assert_array_equal(X[:, -1], t)
    for tid, label in zip(ds.trial_ids, ds.labels, strict=True):
        assert set(y[groups == tid]) == {label}
    # row i of trial 0 is snapshot i
    np.testing.assert_array_equal(X[:T, :J], ds.snapshots[0])


def test_window_rows_padding() -> None:
    s = np.arange(2 * 4 * 2, dtype=float).reshape(2, 4, 2) + 1.0
    rows, valid = window_rows(s, 3, "edge")
    assert rows.shape == (2, 4, 3 * 2 + 1)
    np.testing.assert_array_equal(rows[0, 0, :6], np.tile(s[0, 0], 3))
    np.testing.assert_array_equal(rows[0, 1, :6], np.concatenate([s[0, 0], s[0, 0], s[0, 1]]))
    np.testing.assert_array_equal(rows[0, 3, :6], s[0, 1:4].ravel())
    zrows, _ = window_rows(s, 3, "zero")
    np.testing.assert_array_equal(zrows[1, 1, :6], np.concatenate([[0, 0], s[1, 0], s[1, 1]]))
    assert valid.all()
    s[0, 1] = np.nan
    _, valid = window_rows(s, 3, "edge")
    np.testing.assert_array_equal(valid[0], [True, False, False, False])


def test_from_records_maps_truth_through_snapshot_ticks() -> None:
    recs = []
    for seed, label in ((7, "peel"), (8, "pulp")):
        snaps = np.ones((T, J)) * seed
        ticks = np.arange(T) * 10 + 5
        medium = np.zeros(T * 10 + 10, dtype=np.int8)
        medium[5 + 10 * 3 :] = 1
        medium[5 + 10 * 12 :] = 2 if label == "peel" else 1
        if label == "peel":
            ticks[20:] = -1
            snaps[20:] = np.nan
        recs.append(
            SimpleNamespace(
                snapshots=snaps,
                label=label,
                seed=seed,
                outcome="stuck_in_peel" if label == "peel" else "success",
                truth={"medium": medium},
                snapshot_ticks=ticks,
            )
        )
    d = SnapshotDataset.from_records(recs)
    assert d.trial_ids.tolist() == [7, 8]
    assert d.truth is not None
    assert d.truth[0, :3].tolist() == ["air"] * 3
    assert d.truth[0, 3] == "pulp" and d.truth[0, 12] == "peel" and d.truth[0, 20] == ""
    assert set(d.truth[1, 3:].tolist()) == {"pulp"}
    assert d.outcomes is not None and d.outcomes.tolist() == ["stuck_in_peel", "success"]
    recs[1].truth = {}
    assert SnapshotDataset.from_records(recs).truth is None


def test_summary_statistics(ds: SnapshotDataset) -> None:
    stats = ds.summary_statistics()
    peel = ds.labels == "peel"
    np.testing.assert_allclose(stats["pulp"].mean, ds.snapshots[~peel].mean(axis=0))
    np.testing.assert_allclose(stats["peel"].mean, np.nanmean(ds.snapshots[peel], axis=0))
    np.testing.assert_allclose(stats["peel"].std, np.nanstd(ds.snapshots[peel], axis=0))
    assert stats["peel"].n_trials[-1] == 48 and stats["pulp"].n_trials[-1] == 50


# ------------------------------------------------------------------ feature maps


def test_unknown_feature_map_lists_the_valid_ones() -> None:
    with pytest.raises(
        UnknownNameError, match=r"feature map 'rms'.*\['paper', 'residual', 'window'\]"
    ):
        make_feature_map("rms")
    with pytest.raises(UnknownNameError, match="Available"):
        MediumClassifier("rms").fit(np.zeros((2, 8)), ["peel", "pulp"])
    with pytest.raises(InvalidValueError, match="parameters"):
        make_feature_map("window", width=3)


@pytest.mark.parametrize("name", ["paper", "residual", "window"])
def test_feature_maps_are_affine_per_time_index(
    name: str, fitted: dict[str, MediumClassifier]
) -> None:
    fm = fitted[name].feature_map_
    rng = np.random.default_rng(3)
    x = rng.normal(size=(5, fm.window * J))
    for t in (0, 7, 23):
        feats = fm.transform(x.reshape(5, fm.window, J), np.full(5, t))
        a, c = fm.affine(t)
        np.testing.assert_allclose(feats, x @ a.T + c, rtol=1e-12, atol=1e-12)
    copy = type(fm).from_dict(json.loads(json.dumps(fm.to_dict())))
    np.testing.assert_array_equal(
        copy.transform(x.reshape(5, fm.window, J), np.full(5, 4)),
        fm.transform(x.reshape(5, fm.window, J), np.full(5, 4)),
    )


def test_residual_statistics_are_those_of_the_pulp_trials(
    ds: SnapshotDataset, fitted: dict[str, MediumClassifier]
) -> None:
    fm = fitted["residual"].feature_map_
    pulp = ds.snapshots[ds.labels == "pulp"]
    np.testing.assert_allclose(fm.mean_, pulp.mean(axis=0), rtol=1e-12)
    np.testing.assert_allclose(fm.std_, pulp.std(axis=0, ddof=1), rtol=1e-12)
    e = ds.snapshots[0, 5]
    feats = fm.transform(e[None], [5])
    np.testing.assert_allclose(feats[0, :J], (e - pulp[:, 5].mean(0)) / pulp[:, 5].std(0, ddof=1))
    assert feats[0, J] == 5
    with pytest.raises(InvalidValueError, match=r"trained range \[0, 23\]"):
        fm.transform(e[None], [24])


def test_residual_borrows_the_nearest_time_index() -> None:
    fm = make_feature_map("residual")
    e = np.array([[1.0], [3.0], [5.0], [7.0], [0.0]])
    t = np.array([0, 0, 1, 1, 2])
    fm.fit(e, t, np.array(["pulp", "pulp", "pulp", "pulp", "peel"]))
    np.testing.assert_allclose(fm.mean_[:, 0], [2.0, 6.0, 6.0])


# -------------------------------------------------------------------- classifier


def test_matches_sklearn_logistic_regression(
    ds: SnapshotDataset, fitted: dict[str, MediumClassifier]
) -> None:
    clf = fitted["paper"]
    X, y, _, _ = ds.to_xy()
    Z = StandardScaler().fit_transform(X)
    ref = LogisticRegression(C=0.5, tol=1e-6, max_iter=1000).fit(Z, y)
    np.testing.assert_allclose(clf.coef_, ref.coef_, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(clf.intercept_, ref.intercept_, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(clf.predict_proba(X), ref.predict_proba(Z), atol=1e-12)
    assert clf.classes_.tolist() == ["peel", "pulp"] and clf.peel_col_ == 0
    assert clf.n_features_in_ == 8 and clf.time_range_ == (0, 23)
    # the peel class is shifted up on joint 1 (index 0): its weight for "pulp" is negative
    assert clf.coef_[0, 0] < 0 and clf.coef_[0, 2] < 0 and clf.coef_[0, 1] > 0
    np.testing.assert_array_equal(
        clf.predict(X), np.where(clf.predict_proba(X)[:, 0] >= 0.5, "peel", "pulp")
    )


def test_C_is_the_inverse_of_the_papers_lambda(ds: SnapshotDataset) -> None:
    lam = 4.0
    X, y, _, _ = ds.to_xy()
    Z = StandardScaler().fit_transform(X)
    yb = (y == "pulp").astype(float)  # sklearn's decision value scores classes_[1]

    def cost(v: np.ndarray) -> tuple[float, np.ndarray]:
        w, b = v[:-1], v[-1]
        z = Z @ w + b
        nll = np.sum(np.logaddexp(0.0, z) - yb * z)
        r = 1.0 / (1.0 + np.exp(-z)) - yb
        grad = np.concatenate([Z.T @ r + lam * w, [r.sum()]])
        return nll + 0.5 * lam * w @ w, grad

    opt = minimize(cost, np.zeros(Z.shape[1] + 1), jac=True, method="BFGS", options={"gtol": 1e-9})
    clf = MediumClassifier(C=1.0 / lam, tol=1e-10).fit(X, y)
    np.testing.assert_allclose(clf.coef_[0], opt.x[:-1], atol=1e-5)
    np.testing.assert_allclose(clf.intercept_[0], opt.x[-1], atol=1e-5)


def _proba_ref(clf: MediumClassifier, effort: np.ndarray, t: int) -> float:
    return float(clf.predict_proba(np.concatenate([effort.ravel(), [t]])[None])[0, clf.peel_col_])


efforts = st.lists(
    st.floats(-40.0, 40.0, allow_nan=False, allow_infinity=False), min_size=J, max_size=J
)


@settings(max_examples=150, deadline=None)
@given(effort=efforts, t=st.integers(0, 23))
def test_proba_one_equals_predict_proba_paper(
    fitted: dict[str, MediumClassifier], effort: list[float], t: int
) -> None:
    clf = fitted["paper"]
    ref = _proba_ref(clf, np.array(effort), t)
    assert abs(clf.proba_one(np.array(effort), t) - ref) <= 1e-12
    assert abs(clf.proba_one(effort, t) - ref) <= 1e-12
    assert abs(clf.proba_one(tuple(effort), float(t)) - ref) <= 1e-12


@settings(max_examples=60, deadline=None)
@given(effort=efforts, t=st.integers(0, 23))
def test_proba_one_equals_predict_proba_residual(
    fitted: dict[str, MediumClassifier], effort: list[float], t: int
) -> None:
    clf = fitted["residual"]
    assert abs(clf.proba_one(np.array(effort), t) - _proba_ref(clf, np.array(effort), t)) <= 1e-12


@settings(max_examples=60, deadline=None)
@given(window=st.lists(efforts, min_size=3, max_size=3), t=st.integers(0, 23))
def test_proba_one_equals_predict_proba_window(
    fitted: dict[str, MediumClassifier], window: list[list[float]], t: int
) -> None:
    clf = fitted["window"]
    w = np.array(window)
    ref = _proba_ref(clf, w, t)
    assert abs(clf.proba_one(w, t) - ref) <= 1e-12
    assert abs(clf.proba_one(window, t) - ref) <= 1e-12
    assert abs(clf.proba_one(w.ravel(), t) - ref) <= 1e-12


def test_proba_one_saturates_without_overflow(fitted: dict[str, MediumClassifier]) -> None:
    clf = fitted["paper"]
    big = 1e6 * np.sign(clf.coef_[0, :J])  # far toward "pulp"
    assert clf.proba_one(big, 3) == 0.0
    assert clf.proba_one(-big, 3) == 1.0


def test_fit_refuses_bad_input(ds: SnapshotDataset) -> None:
    X, y, _, _ = ds.to_xy()
    with pytest.raises(InvalidValueError, match="both classes 'peel' and 'pulp'; got only 'peel'"):
        MediumClassifier().fit(X, np.full(len(X), "peel"))
    bad = X.copy()
    bad[5, 2] = np.nan
    with pytest.raises(InvalidValueError, match=r"X must be finite.*row 5, column 2"):
        MediumClassifier().fit(bad, y)
    bad[5, 2] = np.inf
    with pytest.raises(InvalidValueError, match="finite"):
        MediumClassifier().fit(bad, y)
    with pytest.raises(ShapeError, match=r"got 7 columns \(6 joints\); .*pass n_joints=6"):
        MediumClassifier().fit(X[:, 1:], y)
    with pytest.raises(ShapeError, match="22 columns"):
        MediumClassifier("window").fit(X, y)
    with pytest.raises(InvalidValueError, match="only 'peel' and 'pulp'"):
        MediumClassifier().fit(X, np.where(y == "peel", "rind", y))
    with pytest.raises(InvalidValueError, match="str labels"):
        MediumClassifier().fit(X, (y == "peel").astype(int))
    bad = X.copy()
    bad[0, -1] = 2.5
    with pytest.raises(InvalidValueError, match="time index"):
        MediumClassifier().fit(bad, y)
    with pytest.raises(InvalidValueError, match="C must be > 0"):
        MediumClassifier(C=0.0).fit(X, y)
    # n_joints=None infers the joints from X
    assert MediumClassifier(n_joints=None).fit(X[:, 1:], y).n_joints_ == 6


def test_predict_refuses_bad_input(
    ds: SnapshotDataset, fitted: dict[str, MediumClassifier]
) -> None:
    clf = fitted["paper"]
    X = ds.to_xy().X[:3].copy()
    with pytest.raises(ShapeError, match=r"8 columns.*got 9 columns"):
        clf.predict_proba(np.hstack([X, X[:, :1]]))
    X[1, -1] = 30
    with pytest.raises(InvalidValueError, match=r"trained range \[0, 23\]; got 30"):
        clf.predict_proba(X)
    e = ds.snapshots[0, 0]
    with pytest.raises(InvalidValueError, match=r"trained range \[0, 23\]; got 24"):
        clf.proba_one(e, 24)
    with pytest.raises(InvalidValueError, match="trained range"):
        clf.proba_one(e, -1)
    with pytest.raises(InvalidValueError, match="trained range"):
        clf.proba_one(e, 2.5)
    with pytest.raises(ShapeError, match="7 values"):
        clf.proba_one(e[:6], 3)
    for bad in (np.nan, np.inf, -np.inf):
        x = e.copy()
        x[4] = bad
        with pytest.raises(InvalidValueError, match=r"effort must be finite.*index 4"):
            clf.proba_one(x, 3)
    with pytest.raises(InvalidValueError, match="numeric"):
        clf.proba_one(["a"] * 7, 3)
    with pytest.raises(NotFittedError, match="not fitted"):
        MediumClassifier().proba_one(e, 3)
    with pytest.raises(NotFittedError, match="not fitted"):
        MediumClassifier().predict_proba(X)


def test_sklearn_compatibility(ds: SnapshotDataset) -> None:
    est = MediumClassifier("residual", C=2.0)
    assert est.get_params()["C"] == 2.0 and not hasattr(est, "coef_")
    X, y, groups, _ = ds.to_xy()
    scores = cross_val_score(est, X, y, groups=groups, cv=GroupKFold(3))
    assert scores.shape == (3,) and np.all(scores > 0.6)
    fitted = est.fit(X, y)
    assert fitted is est
    assert not hasattr(clone(est), "coef_")


def test_feature_map_instance_as_parameter(ds: SnapshotDataset) -> None:
    fm = make_feature_map("window", k=1)
    est = MediumClassifier(fm)
    assert est.get_params()["feature_map__k"] == 1
    twin = clone(est)
    assert twin.feature_map is not fm and twin.feature_map.get_params() == {"k": 1, "pad": "edge"}
    est.fit_dataset(ds.subset(np.arange(20)))
    assert est.n_features_in_ == 2 * J + 1 and not fm.fitted  # the instance is not mutated
    est.set_params(feature_map__k=3)
    assert fm.k == 3
    with pytest.raises(InvalidValueError, match="k must be an int >= 0"):
        fm.set_params(k=-1)
    with pytest.raises(InvalidValueError, match="feature_params must be empty"):
        MediumClassifier(fm, feature_params={"k": 2}).fit_dataset(ds)


def test_proba_trace(ds: SnapshotDataset, fitted: dict[str, MediumClassifier]) -> None:
    clf = fitted["paper"]
    grid = clf.proba_trace(ds.snapshots)
    rows, valid = ds.rows()
    np.testing.assert_allclose(grid[valid], clf.predict_proba(rows[valid])[:, 0])
    assert np.isnan(grid[1, 20:]).all() and np.isfinite(grid[1, :20]).all()
    np.testing.assert_array_equal(clf.proba_trace(ds.snapshots[4]), grid[4])


# ------------------------------------------------------------------ persistence


@pytest.mark.parametrize("name", ["paper", "residual", "window"])
def test_save_load_round_trip(
    name: str, tmp_path: object, ds: SnapshotDataset, fitted: dict[str, MediumClassifier]
) -> None:
    clf = fitted[name]
    path = clf.save(tmp_path / f"{name}.json")  # type: ignore[operator]
    data = json.loads(path.read_text())
    assert data["format_version"] == FORMAT_VERSION
    assert data["edgecut_version"] == edgecut.__version__
    assert data["feature_map"]["name"] == name
    assert len(data["training_sha256"]) == 64
    loaded = MediumClassifier.load(path, feature_map=name)
    rows, valid = ds.rows(clf.feature_map_)
    X = rows[valid]
    np.testing.assert_array_equal(loaded.predict_proba(X), clf.predict_proba(X))
    x, t = X[7, :-1], int(X[7, -1])
    assert loaded.proba_one(x, t) == clf.proba_one(x, t)
    assert loaded.get_params() == clf.get_params()


def test_training_hash_depends_on_data(ds: SnapshotDataset) -> None:
    a = MediumClassifier().fit_dataset(ds)
    b = MediumClassifier().fit_dataset(ds.subset(np.arange(90)))
    c = MediumClassifier().fit_dataset(ds)
    assert a.training_sha256_ == c.training_sha256_ != b.training_sha256_


def test_load_refuses_wrong_files(tmp_path: object, fitted: dict[str, MediumClassifier]) -> None:
    d = tmp_path
    path = fitted["paper"].save(d / "m.json")  # type: ignore[operator]
    with pytest.raises(
        ModelFileError, match="feature map 'paper'; expected feature map 'residual'"
    ):
        MediumClassifier.load(path, feature_map="residual")
    data = json.loads(path.read_text())
    data["format_version"] = FORMAT_VERSION + 1
    newer = d / "newer.json"  # type: ignore[operator]
    newer.write_text(json.dumps(data))
    with pytest.raises(ModelFileError, match=f"format_version {FORMAT_VERSION + 1} is newer"):
        MediumClassifier.load(newer)
    other = d / "other.json"  # type: ignore[operator]
    other.write_text(json.dumps({"name": "paper", "seed": 0}))
    with pytest.raises(ModelFileError, match="not an edgecut medium-classifier model"):
        MediumClassifier.load(other)
    listing = d / "list.json"  # type: ignore[operator]
    listing.write_text("[1, 2, 3]")
    with pytest.raises(ModelFileError, match="not an edgecut medium-classifier model"):
        MediumClassifier.load(listing)
    text = d / "model.txt"  # type: ignore[operator]
    text.write_text("coef = 1, 2, 3\n")
    with pytest.raises(ModelFileError, match="is not JSON"):
        MediumClassifier.load(text)
    binary = d / "model.pkl"  # type: ignore[operator]
    binary.write_bytes(b"\x80\x04\x95\xff\xfe")
    with pytest.raises(ModelFileError, match="is not JSON"):
        MediumClassifier.load(binary)
    with pytest.raises(ModelFileError, match="does not exist"):
        MediumClassifier.load(d / "missing.json")  # type: ignore[operator]
    data = json.loads(path.read_text())
    data["coef"] = [[1.0, 2.0]]
    broken = d / "broken.json"  # type: ignore[operator]
    broken.write_text(json.dumps(data))
    with pytest.raises(ModelFileError, match="do not fit feature map 'paper'"):
        MediumClassifier.load(broken)
    del data["scaler"]
    broken.write_text(json.dumps(data))
    with pytest.raises(ModelFileError, match="malformed"):
        MediumClassifier.load(broken)


# ----------------------------------------------------------------------- filters


def test_hmm_filter_by_hand() -> None:
    f = HMMFilter(0.1, prior=0.4, initial=0.5)
    b_pred = 0.5
    p = 0.7
    expected = b_pred * p / 0.4 / (b_pred * p / 0.4 + (1 - b_pred) * (1 - p) / 0.6)
    assert f.update(p) == pytest.approx(expected, abs=1e-15)
    b_pred = expected * 0.9 + (1 - expected) * 0.1
    e2 = b_pred * 0.2 / 0.4 / (b_pred * 0.2 / 0.4 + (1 - b_pred) * 0.8 / 0.6)
    assert f.update(0.2) == pytest.approx(e2, abs=1e-15)


def test_hmm_without_memory_is_the_raw_probability() -> None:
    f = HMMFilter(0.5, prior=0.5)
    for p in (0.1, 0.9, 0.5, 0.33):
        assert f.update(p) == pytest.approx(p, abs=1e-12)


def test_hmm_accumulates_evidence_and_tick_scaling() -> None:
    f = HMMFilter(0.02)
    beliefs = [f.update(0.7) for _ in range(20)]
    assert all(b2 > b1 for b1, b2 in zip(beliefs[:5], beliefs[1:6], strict=True))
    assert beliefs[-1] > 0.95
    a, b = HMMFilter(0.1, tick=0.01), HMMFilter(0.1, tick=0.01)
    a.update(0.9)
    b.update(0.9)
    a.update(0.2, dt=0.02)  # two ticks' worth of switching
    b.update(0.2, dt=0.01)
    assert a.belief != b.belief


def test_logodds_filter() -> None:
    f = LogOddsFilter(time_constant=2.0)
    assert f.update(0.8) == pytest.approx(0.8)  # initial=None: starts at the first reading
    alpha = 1 - math.exp(-0.5)
    lo = math.log(4) + alpha * (math.log(0.2 / 0.8) - math.log(4))
    assert f.update(0.2) == pytest.approx(1 / (1 + math.exp(-lo)))
    g = LogOddsFilter(time_constant=1.0, initial=0.5)
    assert g.update(0.9, dt=1e9) == pytest.approx(0.9)  # a long step forgets the past
    g.reset()
    assert g.belief == 0.5 and g.held == 0


@pytest.mark.parametrize("name", ["none", "hmm", "logodds"])
def test_filters_hold_on_nan(name: str) -> None:
    f = make_filter(name)
    b = f.update(0.8)
    assert f.update(float("nan")) == b and f.held == 1 and f.last_held
    assert f.update(float("nan")) == b and f.held == 2
    f.update(0.3)
    assert not f.last_held
    with pytest.raises(InvalidValueError, match=r"p must be in \[0, 1\]"):
        f.update(1.5)
    with pytest.raises(InvalidValueError, match=r"p must be in \[0, 1\]"):
        f.update(float("inf"))
    with pytest.raises(InvalidValueError, match="dt must be finite and > 0"):
        f.update(0.5, dt=-1.0)
    f.reset()
    assert f.held == 0


def test_filter_registry_and_parameters() -> None:
    with pytest.raises(
        UnknownNameError, match=r"belief filter 'kalman'.*\['hmm', 'logodds', 'none'\]"
    ):
        make_filter("kalman")
    with pytest.raises(InvalidValueError, match=r"switch must be in \[0.0, 0.5\]"):
        HMMFilter(0.7)
    with pytest.raises(InvalidValueError, match="time_constant"):
        LogOddsFilter(0.0)
    assert isinstance(make_filter("none"), PassThroughFilter)


# ------------------------------------------------------------ OnlineMedium


def test_online_window_matches_batch_rows(
    ds: SnapshotDataset, fitted: dict[str, MediumClassifier]
) -> None:
    clf = fitted["window"]
    grid = clf.proba_trace(ds.snapshots[:6])
    np.testing.assert_allclose(trial_beliefs(clf, ds.subset(np.arange(6))), grid, atol=1e-12)
    # continuous mode: several calls per index; the last one at an index is its snapshot
    online = clf.online()
    s = ds.snapshots[0]
    rng = np.random.default_rng(0)
    for k in range(6):
        online.update(s[k] + rng.normal(size=J), k)
        p = online.update(s[k], k)
        assert p == pytest.approx(grid[0, k], abs=1e-12)
    # a skipped index holds the most recent earlier snapshot: [s1, s1, s3] at index 3
    online.reset()
    for k in (0, 1, 3):
        p = online.update(s[k], k)
    assert p == pytest.approx(clf.proba_one(np.stack([s[1], s[1], s[3]]), 3), abs=1e-15)
    zero = MediumClassifier("window", feature_params={"k": 2, "pad": "zero"}).fit_dataset(ds)
    grid0 = zero.proba_trace(ds.snapshots[:2])
    np.testing.assert_allclose(trial_beliefs(zero, ds.subset([0, 1])), grid0, atol=1e-12)


def test_online_holds_and_refuses(ds: SnapshotDataset, fitted: dict[str, MediumClassifier]) -> None:
    online = fitted["paper"].online(HMMFilter(0.05))
    s = ds.snapshots[0]
    b = online.update(s[0], 0)
    nan = np.full(J, np.nan)
    assert online.update(nan, 1) == b and online.held == 1
    assert online.belief_filter is not None and online.belief_filter.held == 1
    online.update(s[2], 2)
    with pytest.raises(StateError, match="went back from 2 to 1"):
        online.update(s[1], 1)
    with pytest.raises(InvalidValueError, match="trained range"):
        online.update(s[1], 40)
    with pytest.raises(ShapeError, match=r"shape \(7,\)"):
        online.update(s[1, :5], 3)
    online.reset()
    assert online.held == 0 and online.belief == 0.5
    raw = fitted["paper"].online()
    assert raw.update(nan, 0) == 0.5 and raw.held == 1


# -------------------------------------------------------------------- metrics


def test_confusion_hand_computed() -> None:
    v = Confusion(tp=673, fn=431, fp=306, tn=750)  # the paper's Table I validation
    assert v.sensitivity == pytest.approx(673 / 1104)
    assert v.specificity == pytest.approx(750 / 1056)
    assert v.misclassification == pytest.approx(737 / 2160)
    assert round(v.sensitivity, 2) == 0.61 and round(v.specificity, 2) == 0.71
    t = Confusion(174, 66, 65, 199)
    assert t.sensitivity == pytest.approx(0.725) and t.specificity == pytest.approx(199 / 264)
    assert round(100 * t.misclassification) == 26
    is_peel = np.array([True, True, True, False, False])
    p = np.array([0.9, 0.5, 0.2, 0.6, 0.1])
    c = Confusion.from_predictions(is_peel, p)
    assert (c.tp, c.fn, c.fp, c.tn) == (2, 1, 1, 1)
    assert math.isnan(Confusion(0, 0, 3, 4).sensitivity)
    from edgecut.medium import table_markdown

    table = table_markdown(v, t)
    assert "| Actual Peel | 673 | 431 | 174 | 66 |" in table
    assert "| Actual Pulp | 306 | 750 | 65 | 199 |" in table
    assert "0.61" in table and "0.75" in table and "34 %" in table and "26 %" in table


def test_metrics_match_sklearn() -> None:
    rng = np.random.default_rng(5)
    y = rng.random(400) < 0.4
    p = np.clip(0.4 + 0.3 * (y - 0.4) + rng.normal(0, 0.2, 400), 0, 1)
    m = compute_metrics(y, p, n_bins=8)
    assert m.roc_auc == pytest.approx(roc_auc_score(y, p))
    assert m.brier == pytest.approx(brier_score_loss(y, p))
    assert m.log_loss == pytest.approx(log_loss(y, np.clip(p, 1e-15, 1 - 1e-15)))
    prob_true, prob_pred = calibration_curve(y, p, n_bins=8)
    rel = m.reliability
    assert rel is not None
    ok = rel.counts > 0
    np.testing.assert_allclose(rel.observed[ok], prob_true)
    np.testing.assert_allclose(rel.mean_predicted[ok], prob_pred)
    ece = np.sum(rel.counts[ok] * np.abs(prob_true - prob_pred)) / 400
    assert m.ece == pytest.approx(ece)
    # a tiny case by hand: bins [0, .5], (.5, 1]
    h = compute_metrics(
        np.array([True, False, True, False]), np.array([0.2, 0.4, 0.9, 0.7]), n_bins=2
    )
    assert h.ece == pytest.approx(0.5 * abs(0.3 - 0.5) + 0.5 * abs(0.8 - 0.5))
    assert h.roc_auc == pytest.approx(0.5)  # 2 of the 4 peel/pulp pairs ranked right
    json.dumps(m.to_dict())


# ---------------------------------------------------------------- evaluation


def test_grouped_kfold_never_splits_a_trial() -> None:
    groups = np.repeat(np.arange(90) * 3 + 1, 24)
    folds = grouped_kfold(groups, 10, seed=4)
    assert len(folds) == 10
    seen = np.zeros(groups.size, dtype=int)
    for f in folds:
        assert set(groups[f.train]).isdisjoint(groups[f.validation])
        assert f.train.size + f.validation.size == groups.size
        assert np.unique(groups[f.validation]).size == 9
        seen[f.validation] += 1
    assert np.all(seen == 1)
    again = grouped_kfold(groups, 10, seed=4)
    assert all(
        np.array_equal(a.validation, b.validation) for a, b in zip(folds, again, strict=True)
    )
    other = grouped_kfold(groups, 10, seed=5)
    assert not all(
        np.array_equal(a.validation, b.validation) for a, b in zip(folds, other, strict=True)
    )
    with pytest.raises(InvalidValueError, match="n_folds=10 needs at least as many trials; got 7"):
        grouped_kfold(np.arange(7), 10)


def test_paper_protocol_split_and_counts() -> None:
    ds = make_dataset(111, seed=2, missing=False)
    r = paper_protocol(ds, seed=3)
    assert r.train_ids.size == 90 and r.test_ids.size == 21
    assert set(r.train_ids).isdisjoint(r.test_ids)
    assert set(r.train_ids) | set(r.test_ids) == set(ds.trial_ids)
    assert len(r.fold_ids) == 10 and all(f.size == 9 for f in r.fold_ids)
    assert sorted(np.concatenate(r.fold_ids)) == sorted(r.train_ids)
    assert r.validation.n == 90 * T and r.test.n == 21 * T
    # the pooled validation counts are the sum of the per-fold counts
    train = ds.subset(np.isin(ds.trial_ids, r.train_ids))
    X, y, groups, _ = train.to_xy()
    tp = fp = 0
    for ids in r.fold_ids:
        val = np.isin(groups, ids)
        m = MediumClassifier().fit(X[~val], y[~val])
        pred = m.predict(X[val])
        tp += int(np.sum((pred == "peel") & (y[val] == "peel")))
        fp += int(np.sum((pred == "peel") & (y[val] == "pulp")))
    assert (r.validation.tp, r.validation.fp) == (tp, fp)
    test = ds.subset(np.isin(ds.trial_ids, r.test_ids))
    tX, ty, _, _ = test.to_xy()
    pred = MediumClassifier().fit(X, y).predict(tX)
    assert r.test.tp == int(np.sum((pred == "peel") & (ty == "peel")))
    assert r.test.tn == int(np.sum((pred == "pulp") & (ty == "pulp")))
    assert 0.6 < r.validation.sensitivity < 1.0 and 0.6 < r.test.specificity < 1.0
    # ground truth scores: air excluded
    assert r.test_truth is not None
    assert r.test_truth.n == int(np.isin(test.truth, ("pulp", "peel")).sum())
    d = r.to_dict()
    json.dumps(d)
    assert d["validation"]["tp"] == r.validation.tp
    assert "| Actual Peel |" in r.table_markdown()
    r2 = paper_protocol(ds, seed=3)
    assert r2.to_dict() == d


def test_paper_protocol_refusals(ds: SnapshotDataset) -> None:
    small = ds.subset(np.arange(8))
    with pytest.raises(InvalidValueError, match="8 trials, fewer than n_folds=10"):
        paper_protocol(small)
    with pytest.raises(InvalidValueError, match="leaves 5 training trials, fewer than n_folds=10"):
        paper_protocol(ds.subset(np.arange(20)), n_test=15)
    one_class = ds.subset(np.flatnonzero(ds.labels == "pulp"))
    with pytest.raises(InvalidValueError, match="both classes"):
        paper_protocol(one_class, n_folds=3)
    with pytest.raises(InvalidValueError, match="classifier parameters"):
        paper_protocol(ds, n_folds=3, gamma=1.0)


def test_stratified_split(ds: SnapshotDataset) -> None:
    r = paper_protocol(ds, n_test=20, n_folds=3, stratify=True, seed=1)
    test_labels = ds.labels[np.isin(ds.trial_ids, r.test_ids)]
    assert test_labels.size == 20 and np.sum(test_labels == "peel") == 10


def test_evaluate_against_truth_excludes_air(
    ds: SnapshotDataset, fitted: dict[str, MediumClassifier]
) -> None:
    ev = evaluate(fitted["paper"], ds)
    assert ds.truth is not None
    assert ev.truth is not None
    assert ev.truth.n == int(np.isin(ds.truth, ("pulp", "peel")).sum())
    assert ev.label.n == int(np.isfinite(ds.snapshots[:, :, 0]).sum())
    filtered = evaluate(fitted["paper"], ds, belief_filter=HMMFilter(0.1))
    assert filtered.label.n == ev.label.n
    assert not np.allclose(filtered.belief, ev.belief, equal_nan=True)
    json.dumps(ev.to_dict())


def test_detection_latency_by_hand() -> None:
    truth = np.array(
        [
            ["air", "pulp", "peel", "peel", "peel"],  # enters at 2, detected at 3 -> 1
            ["air", "pulp", "pulp", "pulp", "pulp"],  # never enters
            ["air", "peel", "peel", "peel", ""],  # enters at 1, never detected
            ["air", "pulp", "pulp", "peel", "peel"],  # enters at 3, already > 0.5 -> 0
        ]
    )
    d = SnapshotDataset(
        np.zeros((4, 5, 2)), np.array(["peel", "pulp", "peel", "peel"]), np.arange(4), truth=truth
    )
    b = np.array(
        [
            [0.1, 0.2, 0.4, 0.6, 0.9],
            [0.9, 0.9, 0.9, 0.9, 0.9],
            [0.1, 0.2, 0.3, 0.4, np.nan],
            [0.1, 0.7, 0.2, 0.8, 0.9],
        ]
    )
    lat = detection_latency(d, b)
    assert lat.trial_ids.tolist() == [0, 2, 3]
    assert lat.entry.tolist() == [2, 1, 3]
    np.testing.assert_array_equal(lat.latency, [1.0, np.nan, 0.0])
    assert lat.median == 0.5 and lat.fraction_detected == pytest.approx(2 / 3)
    assert lat.to_dict()["latency"] == [1.0, None, 0.0]
    no_truth = SnapshotDataset(np.zeros((1, 5, 2)), np.array(["peel"]), np.arange(1))
    with pytest.raises(InvalidValueError, match="needs the per-snapshot ground truth"):
        detection_latency(no_truth, b[:1])
    with pytest.raises(ShapeError, match="beliefs must have shape"):
        detection_latency(d, b[:2])


def test_detection_latency_on_classifier_beliefs(
    ds: SnapshotDataset, fitted: dict[str, MediumClassifier]
) -> None:
    lat = detection_latency(ds, trial_beliefs(fitted["paper"], ds))
    assert lat.n_entered == 50
    assert 0.5 < lat.fraction_detected <= 1.0 and lat.median >= 0


def test_select_C(ds: SnapshotDataset) -> None:
    sel = select_C(ds, grid=(1e-5, 1e-2, 1.0), n_folds=4, seed=0)
    assert sel.scores.shape == (3,)
    assert sel.best_C == sel.grid[int(np.argmin(sel.scores))]
    assert sel.scores[0] > sel.scores[2]  # a huge penalty squashes every probability to 0.5
    auc = select_C(ds, grid=(1e-2, 1.0), n_folds=4, scoring="roc_auc")
    assert auc.best_C == auc.grid[int(np.argmax(auc.scores))]
    with pytest.raises(InvalidValueError, match="scoring must be one of"):
        select_C(ds, scoring="accuracy")
    with pytest.raises(InvalidValueError, match="grid must hold values of C > 0"):
        select_C(ds, grid=(0.0, 1.0))
