"""The medium classifier: logistic regression from joint efforts to Pr(peel).

:class:`MediumClassifier` is a scikit-learn estimator wrapping
``Pipeline(StandardScaler, LogisticRegression(C=C))`` behind a feature map
(:mod:`edgecut.medium.features`). Its ``X`` is the raw row of the feature map's window:
efforts [N·m] (oldest snapshot first) and, in the last column, the time index.

Regularisation
--------------
The paper minimises ``J(w) + (lambda / 2) ||w||^2`` with ``J`` the negative
log-likelihood; scikit-learn minimises ``C * J(w) + (1 / 2) ||w||^2``. Dividing the
paper's cost by ``lambda`` gives scikit-learn's, so **C = 1 / lambda**: a larger ``C`` is
a weaker penalty; ``C = inf`` is the unpenalised fit. The intercept is not penalised
(scikit-learn's ``lbfgs``). The penalty acts on the standardised features.

The control-loop path
---------------------
:meth:`MediumClassifier.proba_one` returns Pr(peel) for one snapshot without
scikit-learn's per-call validation: at fit time the scaler, the feature map and the
logistic model are folded, per time index ``t``, into one affine map
``u_t(x) = a_t + g_t . x`` (``g_t = (w / scale) A_t``, ``a_t = b + (w / scale) . (c_t -
mean)`` with the feature map's ``features = A_t x + c_t``); Pr(peel) ``= 1 / (1 +
exp(-u_t))`` with ``math.exp`` (``u_t`` is the peel logit: scikit-learn's ``coef_``
scores ``classes_[1]``, pulp, so the fold flips its sign). The dot product is a loop over
Python floats for up to 12 values (faster than numpy for the paper's 8, measured) and one
numpy dot for a longer numpy vector (the window map's 22); see ``docs/classifier.md``.
It equals ``predict_proba`` to rounding (1e-12).
Non-finite efforts raise :class:`~edgecut.exceptions.InvalidValueError` (a belief filter
can then hold its last belief, see :class:`OnlineMedium`); a time index that is not a
whole number in the trained range raises too. :class:`OnlineMedium` is the stateful
helper for the loop: it keeps the window of past snapshots and runs an optional
:class:`~edgecut.medium.filters.BeliefFilter`.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
from collections.abc import Mapping, Sequence
from operator import mul
from pathlib import Path
from typing import Any, NoReturn

import numpy as np
import numpy.typing as npt
from sklearn.base import BaseEstimator, ClassifierMixin
from sklearn.exceptions import NotFittedError as SklearnNotFittedError
from sklearn.linear_model import LogisticRegression
from sklearn.pipeline import Pipeline
from sklearn.preprocessing import StandardScaler
from sklearn.utils.validation import check_is_fitted

from edgecut._validation import as_array, describe
from edgecut.exceptions import (
    InvalidValueError,
    ModelFileError,
    NotFittedError,
    ShapeError,
    StateError,
)
from edgecut.medium.features import (
    FEATURE_MAPS,
    LABELS,
    FeatureMap,
    SnapshotDataset,
    make_feature_map,
    window_rows,
)
from edgecut.medium.filters import BeliefFilter

__all__ = ["FORMAT", "FORMAT_VERSION", "MediumClassifier", "OnlineMedium"]

FORMAT = "edgecut.medium.MediumClassifier"
"""The ``format`` field of a saved model."""

FORMAT_VERSION = 1
"""The current model-file format version; newer files are refused."""

_INF = math.inf
_NUMPY_DOT_ABOVE = 12
"""``proba_one`` dots a numpy effort vector with numpy above this many values (measured:
a Python-float loop wins for the paper's 8, numpy for the window map's 22)."""


def _sigmoid(u: float) -> float:
    if u >= 0.0:
        return 1.0 / (1.0 + math.exp(-u))
    e = math.exp(u)
    return e / (1.0 + e)


def _check_labels(y: npt.ArrayLike, n: int) -> np.ndarray:
    arr = np.asarray(y)
    if arr.ndim != 1 or arr.shape[0] != n:
        raise ShapeError(f"y must have shape ({n},), one label per row of X; got shape {arr.shape}")
    if arr.dtype.kind not in "UO":
        raise InvalidValueError(f"y must hold the str labels 'peel'/'pulp'; got {describe(arr)}")
    out = arr.astype(str)
    bad = ~np.isin(out, LABELS)
    if bad.any():
        raise InvalidValueError(f"y must hold only 'peel' and 'pulp'; got {str(out[bad][0])!r}")
    return out


def _check_finite(X: np.ndarray, name: str = "X") -> None:
    if not np.all(np.isfinite(X)):
        r, c = (int(v) for v in np.argwhere(~np.isfinite(X))[0])
        what = "the time index" if c == X.shape[1] - 1 else "an effort"
        raise InvalidValueError(
            f"{name} must be finite (no NaN or Inf); got {X[r, c]} at row {r}, column {c} ({what})"
        )


class MediumClassifier(ClassifierMixin, BaseEstimator):
    """Logistic-regression medium classifier: Pr(peel) from joint efforts and time index.

    A scikit-learn estimator (``clone``, ``get_params``, ``cross_val_score`` work).

    Args:
        feature_map: A name in :data:`~edgecut.medium.features.FEATURE_MAPS`
            (``"paper"``, ``"residual"``, ``"window"``) or a
            :class:`~edgecut.medium.features.FeatureMap` (copied unfitted in ``fit``).
        C: Inverse L2 regularisation strength, ``C = 1 / lambda`` for the paper's
            ``(lambda / 2) ||w||^2``; > 0, ``inf`` for none.
        feature_params: Parameters of a named feature map (e.g. ``{"k": 3}``).
        n_joints: Joints per snapshot; ``X`` must match. ``None`` infers it from ``X``.
        tol: Stopping tolerance of ``lbfgs``.
        max_iter: Iteration limit of ``lbfgs``.

    Attributes:
        classes_: (2,) ``["peel", "pulp"]``: the column order of :meth:`predict_proba`.
        n_features_in_: Columns of ``X``: ``window * n_joints + 1``.
        n_joints_: Joints per snapshot.
        feature_map_: The fitted feature map.
        pipeline_: The fitted ``Pipeline(StandardScaler, LogisticRegression)``.
        coef_: (1, n_features) logistic weights on the standardised features, for the
            decision value of ``classes_[1]`` (``"pulp"``), as scikit-learn's.
        intercept_: (1,) the intercept.
        time_range_: ``(t_min, t_max)`` time indices seen in training; others are refused.
        peel_col_: Column of ``"peel"`` in :meth:`predict_proba`.
        peel_prior_: Fraction of ``"peel"`` rows in training (the HMM filter's prior).
        pulp_belief_: Median Pr(peel) the fitted model gives the training rows labelled
            ``"pulp"`` (the successful trials): the belief of a blade on a good path, the
            set point of the boundary servo (:mod:`edgecut.control`).
        training_sha256_: sha256 of the training ``X`` and ``y``.
        n_iter_: Iterations ``lbfgs`` used.
    """

    def __init__(
        self,
        feature_map: str | FeatureMap = "paper",
        C: float = 1.0,
        *,
        feature_params: Mapping[str, Any] | None = None,
        n_joints: int | None = 7,
        tol: float = 1e-6,
        max_iter: int = 1000,
    ) -> None:
        self.feature_map = feature_map
        self.C = C
        self.feature_params = feature_params
        self.n_joints = n_joints
        self.tol = tol
        self.max_iter = max_iter

    # ------------------------------------------------------------------ parameters

    def _new_feature_map(self) -> FeatureMap:
        if isinstance(self.feature_map, FeatureMap):
            if self.feature_params:
                raise InvalidValueError(
                    "feature_params must be empty when feature_map is a FeatureMap instance; "
                    f"got {dict(self.feature_params)}"
                )
            return self.feature_map.clone()
        return make_feature_map(self.feature_map, **dict(self.feature_params or {}))

    def _check_params(self) -> float:
        try:
            C = float(self.C)
        except (TypeError, ValueError):
            raise InvalidValueError(f"C must be a number > 0; got {describe(self.C)}") from None
        if not (C > 0.0) or math.isnan(C):
            raise InvalidValueError(f"C must be > 0 (inf for no penalty); got {self.C!r}")
        if self.n_joints is not None and (
            isinstance(self.n_joints, bool)
            or int(self.n_joints) != self.n_joints
            or self.n_joints < 1
        ):
            raise InvalidValueError(f"n_joints must be an int >= 1 or None; got {self.n_joints!r}")
        if not (float(self.tol) > 0.0):
            raise InvalidValueError(f"tol must be > 0; got {self.tol!r}")
        if isinstance(self.max_iter, bool) or int(self.max_iter) < 1:
            raise InvalidValueError(f"max_iter must be an int >= 1; got {self.max_iter!r}")
        return C

    def _joints_of(self, n_cols: int, window: int, name: str) -> int:
        if self.n_joints is not None:
            j = int(self.n_joints)
            if n_cols != window * j + 1:
                raise ShapeError(self._columns_message(name, window, j, n_cols))
            return j
        if n_cols < 2 or (n_cols - 1) % window:
            raise ShapeError(
                f"{name} must have window * n_joints + 1 columns (window {window}); got {n_cols}"
            )
        return (n_cols - 1) // window

    def _columns_message(self, name: str, window: int, j: int, n_cols: int) -> str:
        fm = self.feature_map if isinstance(self.feature_map, str) else self.feature_map.name
        got_j = (n_cols - 1) / window
        got = f"{int(got_j)} joints" if got_j == int(got_j) else "not a whole number of joints"
        return (
            f"{name} must have {window * j + 1} columns ({window} x {j} joint efforts [N·m] "
            f"and the time index, feature map {fm!r}); got {n_cols} columns ({got})"
        )

    # ------------------------------------------------------------------------ fit

    def fit(self, X: npt.ArrayLike, y: npt.ArrayLike) -> MediumClassifier:
        """Fit the feature map, the scaler and the logistic model.

        Args:
            X: (n, window * n_joints + 1) rows: efforts [N·m] then the time index
                (whole numbers >= 0); finite.
            y: (n,) ``"peel"``/``"pulp"`` labels; both classes must be present.

        Returns:
            self.

        Raises:
            InvalidValueError: NaN/Inf in ``X``, a time index that is not a whole number,
                labels other than peel/pulp, or only one class.
            ShapeError: ``X`` not 2-D or with a column count that does not match
                ``n_joints`` and the feature map's window.
        """
        C = self._check_params()
        fm = self._new_feature_map()
        Xa = as_array(X, "X", ndim=2)
        n = Xa.shape[0]
        if n == 0:
            raise ShapeError("X must have at least one row; got 0")
        _check_finite(Xa)
        w = fm.window
        j = self._joints_of(Xa.shape[1], w, "X")
        ya = _check_labels(y, n)
        present = np.unique(ya)
        if present.size < 2:
            raise InvalidValueError(
                "y must contain both classes 'peel' and 'pulp'; got only "
                f"{str(present[0])!r} ({n} rows)"
            )
        t = Xa[:, -1]
        if not np.all(t == np.round(t)) or (t < 0).any():
            bad = t[(t != np.round(t)) | (t < 0)][0]
            raise InvalidValueError(
                f"X[:, -1] (the time index) must hold whole numbers >= 0; got {bad!r}"
            )
        efforts = Xa[:, :-1].reshape(n, w, j)
        fm.fit(efforts, t, ya)
        F = fm.transform(efforts, t)
        pipe = Pipeline(
            [
                ("scaler", StandardScaler()),
                (
                    "logistic",
                    LogisticRegression(C=C, tol=float(self.tol), max_iter=int(self.max_iter)),
                ),
            ]
        )
        pipe.fit(F, ya)
        peel_col = int(np.flatnonzero(pipe.classes_ == "peel")[0])
        pulp_belief = float(np.median(pipe.predict_proba(F[ya == "pulp"])[:, peel_col]))
        h = hashlib.sha256()
        h.update(np.ascontiguousarray(Xa).tobytes())
        h.update(repr(Xa.shape).encode())
        h.update("\0".join(ya.tolist()).encode())
        self._set_fitted(
            fm,
            pipe,
            n_features_in=Xa.shape[1],
            n_joints=j,
            time_range=(int(t.min()), int(t.max())),
            peel_prior=float(np.mean(ya == "peel")),
            pulp_belief=pulp_belief,
            sha=h.hexdigest(),
            n_samples=n,
        )
        return self

    def fit_dataset(self, dataset: SnapshotDataset) -> MediumClassifier:
        """Fit on every usable snapshot of a dataset, each labelled by its trial.

        Args:
            dataset: The trials; rows with a missing snapshot in the window are dropped.

        Returns:
            self.
        """
        if not isinstance(dataset, SnapshotDataset):
            raise InvalidValueError(f"dataset must be a SnapshotDataset; got {describe(dataset)}")
        xy = dataset.to_xy(self._new_feature_map())
        return self.fit(xy.X, xy.y)

    def _set_fitted(
        self,
        fm: FeatureMap,
        pipe: Pipeline,
        *,
        n_features_in: int,
        n_joints: int,
        time_range: tuple[int, int],
        peel_prior: float,
        sha: str,
        pulp_belief: float | None = None,
        n_samples: int,
    ) -> None:
        lr: LogisticRegression = pipe.named_steps["logistic"]
        self.feature_map_ = fm
        self.pipeline_ = pipe
        self.classes_ = np.asarray(lr.classes_).copy()
        self.n_features_in_ = int(n_features_in)
        self.n_joints_ = int(n_joints)
        self.coef_ = np.array(lr.coef_, dtype=np.float64)
        self.intercept_ = np.array(lr.intercept_, dtype=np.float64)
        self.n_iter_ = np.array(getattr(lr, "n_iter_", [0])).copy()
        self.time_range_ = time_range
        self.peel_col_ = int(np.flatnonzero(self.classes_ == "peel")[0])
        self.peel_prior_ = peel_prior
        self.pulp_belief_ = pulp_belief
        self.training_sha256_ = sha
        self.n_training_samples_ = int(n_samples)
        self._fold_ = self._fold()

    def _fold(self) -> tuple[int, int, list[tuple[float, list[float], np.ndarray]], bool]:
        """Per time index ``(a_t, g_t, g_t as an array)``: Pr(peel) = sigmoid(a_t + g_t . x)."""
        scaler: StandardScaler = self.pipeline_.named_steps["scaler"]
        w = self.coef_[0] / scaler.scale_
        sign = 1.0 if self.peel_col_ == 1 else -1.0  # coef_ scores classes_[1]
        t0, t1 = self.time_range_
        table: list[tuple[float, list[float], np.ndarray]] = []
        for t in range(t0, t1 + 1):
            a_mat, c = self.feature_map_.affine(t)
            g = w @ a_mat
            a = float(self.intercept_[0] + w @ (c - scaler.mean_))
            g_list = [sign * float(v) for v in g]
            table.append((sign * a, g_list, np.array(g_list)))
        n_raw = self.n_features_in_ - 1
        return t0, n_raw, table, n_raw > _NUMPY_DOT_ABOVE

    # -------------------------------------------------------------------- predict

    def __sklearn_is_fitted__(self) -> bool:
        return hasattr(self, "_fold_")

    def _check_fitted(self) -> None:
        try:
            check_is_fitted(self)
        except SklearnNotFittedError:
            raise NotFittedError(
                f"this {type(self).__name__} is not fitted; call fit (or load a saved model) first"
            ) from None

    def _check_X(self, X: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        self._check_fitted()
        Xa = as_array(X, "X", ndim=2)
        if Xa.shape[1] != self.n_features_in_:
            w = self.feature_map_.window
            raise ShapeError(self._columns_message("X", w, self.n_joints_, Xa.shape[1]))
        _check_finite(Xa)
        t = Xa[:, -1]
        t0, t1 = self.time_range_
        bad = (t != np.round(t)) | (t < t0) | (t > t1)
        if bad.any():
            raise InvalidValueError(
                f"time index (X[:, -1]) must be a whole number in the trained range "
                f"[{t0}, {t1}]; got {float(t[bad][0])!r}"
            )
        n = Xa.shape[0]
        F = self.feature_map_.transform(
            Xa[:, :-1].reshape(n, self.feature_map_.window, self.n_joints_), t
        )
        return Xa, F

    def predict_proba(self, X: npt.ArrayLike) -> np.ndarray:
        """Class probabilities.

        Args:
            X: (n, n_features_in_) rows (efforts [N·m], time index).

        Returns:
            (n, 2) probabilities, columns in ``classes_`` order (``"peel"``, ``"pulp"``).
        """
        _, F = self._check_X(X)
        return np.asarray(self.pipeline_.predict_proba(F))

    def decision_function(self, X: npt.ArrayLike) -> np.ndarray:
        """(n,) logit of ``classes_[1]`` (``"pulp"``), as scikit-learn's."""
        _, F = self._check_X(X)
        return np.asarray(self.pipeline_.decision_function(F))

    def predict(self, X: npt.ArrayLike) -> np.ndarray:
        """(n,) labels: ``"peel"`` where Pr(peel) >= 0.5, else ``"pulp"``."""
        p = self.predict_proba(X)[:, self.peel_col_]
        return np.where(p >= 0.5, "peel", "pulp")

    def proba_peel(self, X: npt.ArrayLike) -> np.ndarray:
        """(n,) Pr(peel) of rows (``predict_proba(X)[:, peel_col_]``)."""
        return self.predict_proba(X)[:, self.peel_col_]

    def proba_trace(self, snapshots: npt.ArrayLike) -> np.ndarray:
        """Pr(peel) at every snapshot of one trial or many.

        Args:
            snapshots: (n_snapshots, n_joints) or (n_trials, n_snapshots, n_joints)
                efforts [N·m]; NaN rows are missing snapshots.

        Returns:
            (n_snapshots,) or (n_trials, n_snapshots) Pr(peel), NaN where a snapshot of
            the window is missing.
        """
        self._check_fitted()
        s = as_array(snapshots, "snapshots")
        single = s.ndim == 2
        if single:
            s = s[None]
        if s.ndim != 3 or s.shape[2] != self.n_joints_:
            raise ShapeError(
                f"snapshots must have shape (n_snapshots, {self.n_joints_}) or (n_trials, "
                f"n_snapshots, {self.n_joints_}); got shape {np.shape(snapshots)}"
            )
        rows, valid = window_rows(s, self.feature_map_.window, self.feature_map_.pad)
        out = np.full(valid.shape, np.nan)
        if valid.any():
            out[valid] = self.proba_peel(rows[valid])
        return out[0] if single else out

    def proba_one(self, effort: Any, time_index: int | float) -> float:
        """Pr(peel) of one snapshot: the fast path for the control loop.

        Equal to ``predict_proba([[*effort, time_index]])[0, peel_col_]`` to 1e-12, in
        about a microsecond (no scikit-learn validation; see the module docstring).

        Args:
            effort: (n_joints,) efforts [N·m] (a numpy array, list or tuple); for the
                ``"window"`` map the (k + 1, n_joints) window, oldest row first (or it
                flattened).
            time_index: The snapshot index, a whole number in ``time_range_``.

        Returns:
            Pr(peel) in [0, 1].

        Raises:
            InvalidValueError: A NaN or Inf effort (no number is returned: the caller's
                filter holds its belief), or a time index outside the trained range or
                not whole.
            ShapeError: The wrong number of values.
            NotFittedError: Before ``fit``.
        """
        fold = self.__dict__.get("_fold_")
        if fold is None:
            raise NotFittedError(
                f"this {type(self).__name__} is not fitted; call fit (or load a saved model) first"
            )
        t0, n_raw, table, dot_numpy = fold
        if type(time_index) is int:
            k = time_index - t0
        else:
            try:
                tf = float(time_index)
            except (TypeError, ValueError):
                raise InvalidValueError(
                    f"time_index must be a whole number; got {describe(time_index)}"
                ) from None
            k = int(tf) - t0 if tf.is_integer() else -1
        if k < 0 or k >= len(table):
            t1 = t0 + len(table) - 1
            raise InvalidValueError(
                f"time_index must be a whole number in the trained range [{t0}, {t1}]; "
                f"got {time_index!r}"
            )
        a, g, g_arr = table[k]
        # a long numpy vector: one numpy dot; otherwise a loop over Python floats (faster
        # for the paper's 8 values, measured in benchmarks/bench_classifier.py)
        try:
            if type(effort) is np.ndarray:
                if effort.size != n_raw:
                    self._raise_shape(effort, n_raw)
                if dot_numpy:
                    x: Any = effort.ravel()
                    u = a + float(np.dot(g_arr, x))
                else:
                    x = effort.ravel().tolist()
                    u = a + sum(map(mul, g, x))
            else:
                if type(effort) is list or type(effort) is tuple:
                    x = effort
                    if x and type(x[0]) in (list, tuple, np.ndarray):
                        x = np.asarray(effort, dtype=np.float64).ravel().tolist()
                else:
                    x = np.asarray(effort, dtype=np.float64).ravel().tolist()
                if len(x) != n_raw:
                    self._raise_shape(effort, n_raw)
                u = a + sum(map(mul, g, x))
        except ShapeError:
            raise
        except (TypeError, ValueError):
            raise InvalidValueError(f"effort must be numeric; got {describe(effort)}") from None
        if u - u != 0.0:  # NaN or Inf somewhere
            self._raise_nonfinite(x)
        return _sigmoid(u)

    def _raise_shape(self, effort: Any, n_raw: int) -> NoReturn:
        raise ShapeError(
            f"effort must have {n_raw} values ({self.feature_map_.window} x "
            f"{self.n_joints_} joint efforts [N·m]); got {describe(effort)}"
        )

    def _raise_nonfinite(self, x: Any) -> NoReturn:
        values = x.tolist() if isinstance(x, np.ndarray) else list(x)
        for i, v in enumerate(values):
            if not math.isfinite(float(v)):
                raise InvalidValueError(
                    f"effort must be finite (no NaN or Inf); got {v} at index {i}"
                )
        raise InvalidValueError("effort is too large: the decision value is not finite")

    def online(self, belief_filter: BeliefFilter | None = None) -> OnlineMedium:
        """A fresh :class:`OnlineMedium` for the control loop (optional filter, off by default)."""
        return OnlineMedium(self, belief_filter)

    # --------------------------------------------------------------- persistence

    def to_dict(self) -> dict[str, Any]:
        """The fitted model as JSON-safe data (no pickle).

        Returns:
            A dictionary with ``format``, ``format_version``, ``edgecut_version``, the
            parameters, the feature map (name, parameters, fitted state), the classes,
            the scaler's mean and scale, the coefficients, the trained time range and
            the sha256 of the training data.
        """
        from edgecut._version import __version__

        self._check_fitted()
        scaler: StandardScaler = self.pipeline_.named_steps["scaler"]
        C = float(self.C)
        return {
            "format": FORMAT,
            "format_version": FORMAT_VERSION,
            "edgecut_version": __version__,
            "params": {
                "feature_map": self.feature_map_.name,
                "feature_params": self._feature_params_json(),
                "C": "inf" if C == _INF else C,
                "n_joints": self.n_joints,
                "tol": float(self.tol),
                "max_iter": int(self.max_iter),
            },
            "feature_map": self.feature_map_.to_dict(),
            "classes": [str(c) for c in self.classes_],
            "n_features_in": self.n_features_in_,
            "n_joints": self.n_joints_,
            "time_range": list(self.time_range_),
            "scaler": {
                "mean": scaler.mean_.tolist(),
                "scale": scaler.scale_.tolist(),
                "var": scaler.var_.tolist(),
            },
            "coef": self.coef_.tolist(),
            "intercept": self.intercept_.tolist(),
            "n_iter": self.n_iter_.tolist(),
            "peel_prior": self.peel_prior_,
            "pulp_belief": self.pulp_belief_,
            "n_training_samples": self.n_training_samples_,
            "training_sha256": self.training_sha256_,
        }

    def _feature_params_json(self) -> dict[str, Any] | None:
        if isinstance(self.feature_map, FeatureMap):
            return self.feature_map.get_params() or None
        if not self.feature_params:
            return None
        return json.loads(json.dumps(dict(self.feature_params), allow_nan=False))

    @classmethod
    def from_dict(
        cls, data: Mapping[str, Any], *, feature_map: str | None = None
    ) -> MediumClassifier:
        """Rebuild a fitted classifier from :meth:`to_dict` output.

        Args:
            data: The model dictionary.
            feature_map: If given, the feature map the model must use.

        Raises:
            ModelFileError: Not a model, a newer format version, another feature map
                than demanded, or malformed contents.
        """
        if not isinstance(data, Mapping) or data.get("format") != FORMAT:
            got = data.get("format") if isinstance(data, Mapping) else describe(data)
            raise ModelFileError(
                f"not an edgecut medium-classifier model: expected format {FORMAT!r}; got {got!r}"
            )
        version = data.get("format_version")
        if not isinstance(version, int) or isinstance(version, bool):
            raise ModelFileError(f"format_version must be an int; got {version!r}")
        if version > FORMAT_VERSION:
            raise ModelFileError(
                f"model format_version {version} is newer than this edgecut reads "
                f"({FORMAT_VERSION}); upgrade edgecut (model written by edgecut "
                f"{data.get('edgecut_version')!r})"
            )
        fm_data = data.get("feature_map")
        fm_name = fm_data.get("name") if isinstance(fm_data, Mapping) else None
        if feature_map is not None and fm_name != feature_map:
            raise ModelFileError(
                f"model uses feature map {fm_name!r}; expected feature map {feature_map!r}"
            )
        try:
            return cls._from_dict(data)
        except (KeyError, TypeError, ValueError, IndexError) as exc:
            if isinstance(exc, ModelFileError):
                raise
            raise ModelFileError(f"malformed medium-classifier model: {exc!r}") from None

    @classmethod
    def _from_dict(cls, data: Mapping[str, Any]) -> MediumClassifier:
        params = data["params"]
        C = _INF if params["C"] == "inf" else float(params["C"])
        fm = FeatureMap.from_dict(data["feature_map"])
        if fm.name not in FEATURE_MAPS:  # pragma: no cover - from_dict already checked
            raise ModelFileError(f"unknown feature map {fm.name!r}")
        est = cls(
            feature_map=fm.name,
            C=C,
            feature_params=params.get("feature_params"),
            n_joints=params["n_joints"],
            tol=float(params["tol"]),
            max_iter=int(params["max_iter"]),
        )
        if est._new_feature_map().get_params() != fm.get_params():
            raise ModelFileError(
                f"model parameters feature_params={params.get('feature_params')!r} do not "
                f"match its fitted feature map {fm!r}"
            )
        nf = int(data["n_features_in"])
        j = int(data["n_joints"])
        classes = np.array([str(c) for c in data["classes"]])
        if sorted(classes.tolist()) != list(LABELS):
            raise ModelFileError(f"classes must be {list(LABELS)}; got {classes.tolist()}")
        n_feat = fm.n_features(j)
        mean = np.array(data["scaler"]["mean"], dtype=np.float64)
        scale = np.array(data["scaler"]["scale"], dtype=np.float64)
        var = np.array(data["scaler"]["var"], dtype=np.float64)
        coef = np.array(data["coef"], dtype=np.float64)
        intercept = np.array(data["intercept"], dtype=np.float64)
        if (
            nf != fm.window * j + 1
            or mean.shape != (n_feat,)
            or scale.shape != (n_feat,)
            or var.shape != (n_feat,)
            or coef.shape != (1, n_feat)
            or intercept.shape != (1,)
            or not np.all(scale > 0)
        ):
            raise ModelFileError(
                f"model arrays do not fit feature map {fm.name!r} with {j} joints "
                f"({n_feat} features)"
            )
        for name, arr in (("mean", mean), ("scale", scale), ("coef", coef)):
            if not np.all(np.isfinite(arr)):
                raise ModelFileError(f"model {name} must be finite")
        scaler = StandardScaler()
        scaler.mean_, scaler.scale_, scaler.var_ = mean, scale, var
        scaler.n_features_in_ = n_feat
        scaler.n_samples_seen_ = int(data["n_training_samples"])
        lr = LogisticRegression(C=C, tol=est.tol, max_iter=est.max_iter)
        lr.coef_, lr.intercept_, lr.classes_ = coef, intercept, classes
        lr.n_features_in_ = n_feat
        lr.n_iter_ = np.array(data.get("n_iter", [0]), dtype=np.int32)
        pipe = Pipeline([("scaler", scaler), ("logistic", lr)])
        t0, t1 = (int(v) for v in data["time_range"])
        est._set_fitted(
            fm,
            pipe,
            n_features_in=nf,
            n_joints=j,
            time_range=(t0, t1),
            peel_prior=float(data["peel_prior"]),
            pulp_belief=None if data.get("pulp_belief") is None else float(data["pulp_belief"]),
            sha=str(data["training_sha256"]),
            n_samples=int(data["n_training_samples"]),
        )
        return est

    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write the model as JSON (see :meth:`to_dict`); returns the path."""
        p = Path(path)
        p.write_text(json.dumps(self.to_dict(), indent=1, allow_nan=False) + "\n", encoding="utf-8")
        return p

    @classmethod
    def load(
        cls, path: str | os.PathLike[str], *, feature_map: str | None = None
    ) -> MediumClassifier:
        """Read a model written by :meth:`save`.

        Args:
            path: The JSON file.
            feature_map: If given, refuse a model of another feature map.

        Raises:
            ModelFileError: No such file, not JSON, not a model, a newer format, another
                feature map than demanded, or malformed.
        """
        p = Path(path)
        try:
            text = p.read_text(encoding="utf-8")
        except FileNotFoundError:
            raise ModelFileError(f"model file {str(p)!r} does not exist") from None
        except UnicodeDecodeError:
            raise ModelFileError(f"model file {str(p)!r} is not JSON (not UTF-8 text)") from None
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise ModelFileError(f"model file {str(p)!r} is not JSON: {exc}") from None
        return cls.from_dict(data, feature_map=feature_map)


class OnlineMedium:
    """Per-call Pr(peel) for the control loop: the window of past snapshots and a filter.

    Call :meth:`update` with the current efforts and the snapshot index (in the paper's
    mode once per snapshot; in continuous mode at every tick). The last effort seen at a
    time index becomes that index's snapshot for the windows of later indices, so the
    ``"window"`` map sees what it was trained on; before the first index seen the window
    is padded as in training; an index skipped by the caller is filled with the most
    recent earlier snapshot.

    Non-finite efforts do not raise here: the belief is held (the filter's
    ``update(nan)``, or the last belief without a filter; 0.5 before any) and
    :attr:`held` counts such calls. A time index outside the trained range raises
    :class:`~edgecut.exceptions.InvalidValueError`; one smaller than the last raises
    :class:`~edgecut.exceptions.StateError` (call :meth:`reset` between trials).

    Args:
        classifier: A fitted :class:`MediumClassifier`.
        belief_filter: Optional temporal filter over the per-call probability (off by
            default: the raw Pr(peel) is the belief).

    Attributes:
        raw: The last unfiltered Pr(peel) (NaN before any).
        belief: The last belief returned.
        held: Calls whose input was not finite.
    """

    def __init__(
        self, classifier: MediumClassifier, belief_filter: BeliefFilter | None = None
    ) -> None:
        if not isinstance(classifier, MediumClassifier):
            raise InvalidValueError(
                f"classifier must be a MediumClassifier; got {describe(classifier)}"
            )
        classifier._check_fitted()
        if belief_filter is not None and not isinstance(belief_filter, BeliefFilter):
            raise InvalidValueError(
                f"belief_filter must be a BeliefFilter or None; got {describe(belief_filter)}"
            )
        self.classifier = classifier
        self.belief_filter = belief_filter
        self._window = classifier.feature_map_.window
        self._pad = classifier.feature_map_.pad
        self._nj = classifier.n_joints_
        self.reset()

    def reset(self) -> None:
        """Forget the trial: the window, the filter's belief and the held count."""
        self._hist: list[list[float]] = []  # snapshots of the last k past indices
        self._first_x: list[float] | None = None  # snapshot of the first index (edge pad)
        self._cur_t: int | None = None  # index of the current, not yet final, snapshot
        self._cur_x: list[float] = []
        self._last_t: int | None = None
        self.raw = math.nan
        self.held = 0
        if self.belief_filter is not None:
            self.belief_filter.reset()
            self.belief = self.belief_filter.belief
        else:
            self.belief = 0.5

    def update(
        self, effort: Sequence[float] | np.ndarray, time_index: int, dt: float | None = None
    ) -> float:
        """Pr(peel) (filtered when a filter is set) for the current efforts.

        Args:
            effort: (n_joints,) current efforts [N·m].
            time_index: Current snapshot index (whole number, not decreasing).
            dt: Time since the last call [s], passed to the filter.

        Returns:
            The belief Pr(peel) in [0, 1].
        """
        if isinstance(effort, np.ndarray):
            x = effort.tolist()
        else:
            try:
                x = [float(v) for v in effort]
            except (TypeError, ValueError):
                raise InvalidValueError(
                    f"effort must be {self._nj} numbers; got {describe(effort)}"
                ) from None
        if len(x) != self._nj:
            raise ShapeError(f"effort must have shape ({self._nj},); got {describe(effort)}")
        if not isinstance(time_index, (int, np.integer)):
            tf = float(time_index)
            if not tf.is_integer():
                raise InvalidValueError(f"time_index must be a whole number; got {time_index!r}")
            time_index = int(tf)
        t = int(time_index)
        if self._last_t is not None and t < self._last_t:
            raise StateError(
                f"time_index went back from {self._last_t} to {t}; call reset() between trials"
            )
        if not all(math.isfinite(v) for v in x):
            self.held += 1
            if self.belief_filter is not None:
                self.belief = self.belief_filter.update(math.nan, dt)
            return self.belief
        if self._window == 1:
            row: list[float] = x
        else:
            row = self._window_row(x, t)
        p = self.classifier.proba_one(row, t)
        self._last_t = t
        self.raw = p
        self.belief = p if self.belief_filter is None else self.belief_filter.update(p, dt)
        return self.belief

    def _window_row(self, x: list[float], t: int) -> list[float]:
        k = self._window - 1
        cur_t = self._cur_t
        if cur_t is not None and t > cur_t:  # the last reading at cur_t is its snapshot
            if self._first_x is None:
                self._first_x = self._cur_x
            hist = self._hist
            hist.extend([self._cur_x] * min(t - cur_t, k))  # a skipped index holds it
            if len(hist) > k:
                del hist[: len(hist) - k]
        self._cur_t, self._cur_x = t, x
        row: list[float] = []
        n_pad = k - len(self._hist)
        if n_pad > 0:
            if self._pad == "edge":
                pad = x if self._first_x is None else self._first_x
            else:
                pad = [0.0] * self._nj
            for _ in range(n_pad):
                row.extend(pad)
        for v in self._hist:
            row.extend(v)
        row.extend(x)
        return row
