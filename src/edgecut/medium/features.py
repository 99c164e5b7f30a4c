"""The snapshot dataset and the feature maps of the medium classifier.

A trial of the nominal path yields :data:`N_SNAPSHOTS` (24) snapshots of the arm's joint
efforts, one at the end of each path segment; the time index of snapshot ``k`` is ``k``.
:class:`SnapshotDataset` holds many such trials with the paper's per-trial label
(``"peel"`` for a trial that got stuck in the peel, ``"pulp"`` otherwise) and, from the
simulator, the per-snapshot ground truth of the medium at the blade.

The classifier's raw input row
------------------------------
Every feature map reads the same kind of row, ``x = [e_{t-w+1}, ..., e_{t-1}, e_t, t]``:
the efforts [N·m] of the current snapshot and of the ``w - 1`` snapshots before it, oldest
first, flattened, followed by the time index ``t``. ``w`` is the map's :attr:`window`
(1 for ``"paper"`` and ``"residual"``, ``k + 1`` for ``"window"``), so a row has
``w * n_joints + 1`` columns; with the paper's map and 7 joints, the paper's 8 values.
:meth:`SnapshotDataset.to_xy` builds these rows; :class:`~edgecut.medium.MediumClassifier`
takes them as its ``X``.

Feature maps
------------
Picked by name from :data:`FEATURE_MAPS` with :func:`make_feature_map`:

* ``"paper"`` (:class:`PaperFeatures`): the efforts and the time index, as the paper.
* ``"residual"`` (:class:`ResidualFeatures`): each effort as a residual against the
  expected effort of a successful trial at the same time index,
  ``(e_j - mu_{t,j}) / sigma_{t,j}``, plus ``t``; ``mu`` and ``sigma`` are the mean and
  standard deviation over the ``"pulp"``-labelled training snapshots at that time index
  (the predictive model of the expected sensor trace of Pastor et al., 2011, which the
  paper cites).
* ``"window"`` (:class:`WindowFeatures`): the current snapshot and the ``k`` before it
  (default ``k = 2``), plus ``t``.

Each is affine in the row for a fixed time index (:meth:`FeatureMap.affine`), which is
what lets the classifier fold the whole pipeline into one dot product per call.
Standardisation is not part of a feature map: it is the classifier pipeline's scaler.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any, ClassVar, NamedTuple

import numpy as np
import numpy.typing as npt

from edgecut._validation import as_array, check_positive, describe
from edgecut.exceptions import InvalidValueError, ShapeError, UnknownNameError
from edgecut.media import MEDIUM_NAMES

__all__ = [
    "FEATURE_MAPS",
    "LABELS",
    "MEDIUM_NAMES",
    "N_SNAPSHOTS",
    "FeatureMap",
    "PaperFeatures",
    "ResidualFeatures",
    "SnapshotDataset",
    "SummaryStatistics",
    "WindowFeatures",
    "XY",
    "make_feature_map",
    "window_rows",
]

N_SNAPSHOTS = 24
"""Snapshots per trial in the paper (one per segment of the nominal path)."""

LABELS = ("peel", "pulp")
"""The two class names, in the order of ``classes_`` (sorted)."""

MISSING = ""
"""Ground truth of a snapshot that was never taken (the trial ended first)."""

PADS = ("edge", "zero")


# --------------------------------------------------------------------------------------
# dataset
# --------------------------------------------------------------------------------------


class XY(NamedTuple):
    """The rows of a dataset for a feature map (see the module docstring).

    Attributes:
        X: (n_rows, window * n_joints + 1) raw classifier input: efforts [N·m], oldest
            snapshot first, then the time index.
        y: (n_rows,) str: the trial label of each row.
        groups: (n_rows,) int: the trial id of each row (for grouped cross-validation).
        time_index: (n_rows,) int: the snapshot index of each row.
    """

    X: np.ndarray
    y: np.ndarray
    groups: np.ndarray
    time_index: np.ndarray


class SummaryStatistics(NamedTuple):
    """Per-time-index statistics of one label's trials (the paper's Figure 4).

    Attributes:
        mean: (n_snapshots, n_joints) mean effort [N·m] over the trials.
        std: (n_snapshots, n_joints) population standard deviation [N·m] (NaN where no trial).
        n_trials: (n_snapshots,) int: trials with that snapshot present.
    """

    mean: np.ndarray
    std: np.ndarray
    n_trials: np.ndarray


def _readonly(arr: np.ndarray) -> np.ndarray:
    arr.setflags(write=False)
    return arr


def _as_str_array(value: Any, name: str, n: int) -> np.ndarray:
    arr = np.asarray(value)
    if arr.dtype.kind not in "UO":
        raise InvalidValueError(f"{name} must be an array of str; got {describe(arr)}")
    if arr.shape != (n,):
        raise ShapeError(f"{name} must have shape ({n},), one per trial; got shape {arr.shape}")
    return np.array([str(v) for v in arr.tolist()], dtype=str).reshape(n)


def _as_truth(value: Any, shape: tuple[int, int]) -> np.ndarray:
    arr = np.asarray(value)
    if arr.shape != shape:
        raise ShapeError(
            f"truth must have shape {shape}, one medium per snapshot; got shape {arr.shape}"
        )
    if arr.dtype.kind in "iu":
        codes = arr.astype(np.int64)
        bad = (codes < -1) | (codes >= len(MEDIUM_NAMES))
        if bad.any():
            raise InvalidValueError(
                "truth codes must be -1 (missing), 0 (air), 1 (pulp) or 2 (peel); got "
                f"{int(codes[bad][0])}"
            )
        names = np.array((*MEDIUM_NAMES, MISSING), dtype="<U4")
        return names[codes]  # -1 indexes the last entry, MISSING
    if arr.dtype.kind in "UO":
        out = np.array([str(v) for v in arr.ravel().tolist()], dtype="<U4").reshape(shape)
        allowed = (*MEDIUM_NAMES, MISSING)
        bad_s = ~np.isin(out, allowed)
        if bad_s.any():
            raise InvalidValueError(
                f"truth must hold medium names {list(allowed)}; got {str(out[bad_s][0])!r}"
            )
        return out
    raise InvalidValueError(f"truth must be str names or int codes; got {describe(arr)}")


@dataclass(frozen=True, eq=False)
class SnapshotDataset:
    """Effort snapshots of many trials with their labels (the paper's dataset).

    All arrays are copied at construction and stored read-only.

    Attributes:
        snapshots: (n_trials, n_snapshots, n_joints) joint efforts [N·m]; the paper has
            24 snapshots of 7 joints. A snapshot that was never taken (the trial ended
            early) is a row of NaN in every joint; such rows are dropped by :meth:`to_xy`.
            A row NaN in only some joints, or any Inf, is refused.
        labels: (n_trials,) str, ``"peel"`` or ``"pulp"``: the trial's label, given to
            every snapshot of the trial.
        trial_ids: (n_trials,) int, unique (the trial seeds).
        truth: (n_trials, n_snapshots) str or None: ground-truth medium at the blade at
            each snapshot, ``"air"``, ``"pulp"`` or ``"peel"`` (``""`` where the snapshot
            is missing); simulation only. Int codes (0 air, 1 pulp, 2 peel, -1 missing)
            are converted to names.
        outcomes: (n_trials,) str or None: trial outcomes (``"success"``,
            ``"stuck_in_peel"``, ``"segment_torn"``, ...).
    """

    snapshots: np.ndarray
    labels: np.ndarray
    trial_ids: np.ndarray
    truth: np.ndarray | None = None
    outcomes: np.ndarray | None = None

    def __post_init__(self) -> None:
        snaps = as_array(self.snapshots, "snapshots", ndim=3)
        n, t, j = snaps.shape
        if n == 0 or t == 0 or j == 0:
            raise ShapeError(
                f"snapshots must have shape (n_trials, n_snapshots, n_joints) with every "
                f"size > 0; got shape {snaps.shape}"
            )
        if np.isinf(snaps).any():
            where = tuple(int(i) for i in np.argwhere(np.isinf(snaps))[0])
            raise InvalidValueError(
                f"snapshots must not contain Inf; got {snaps[where]} at (trial, snapshot, "
                f"joint) {where}"
            )
        nan = np.isnan(snaps)
        partial = nan.any(axis=2) & ~nan.all(axis=2)
        if partial.any():
            i, k = (int(v) for v in np.argwhere(partial)[0])
            raise InvalidValueError(
                "snapshots: a missing snapshot must be NaN in every joint; got a row NaN in "
                f"only some joints at (trial, snapshot) ({i}, {k})"
            )
        labels = _as_str_array(self.labels, "labels", n)
        bad = ~np.isin(labels, LABELS)
        if bad.any():
            raise InvalidValueError(f"labels must be 'peel' or 'pulp'; got {str(labels[bad][0])!r}")
        ids = np.asarray(self.trial_ids)
        if ids.shape != (n,):
            raise ShapeError(f"trial_ids must have shape ({n},); got shape {ids.shape}")
        if ids.dtype.kind not in "iu":
            if ids.dtype.kind == "f" and np.all(np.isfinite(ids)) and np.all(ids == np.round(ids)):
                ids = ids.astype(np.int64)
            else:
                raise InvalidValueError(f"trial_ids must be integers; got {describe(ids)}")
        ids = ids.astype(np.int64, copy=True)
        if np.unique(ids).size != n:
            vals, counts = np.unique(ids, return_counts=True)
            raise InvalidValueError(
                f"trial_ids must be unique; got {int(vals[counts > 1][0])} more than once"
            )
        truth = None if self.truth is None else _as_truth(self.truth, (n, t))
        outcomes = None if self.outcomes is None else _as_str_array(self.outcomes, "outcomes", n)
        object.__setattr__(self, "snapshots", _readonly(snaps))
        object.__setattr__(self, "labels", _readonly(labels))
        object.__setattr__(self, "trial_ids", _readonly(ids))
        object.__setattr__(self, "truth", None if truth is None else _readonly(truth))
        object.__setattr__(self, "outcomes", None if outcomes is None else _readonly(outcomes))

    @property
    def n_trials(self) -> int:
        """Number of trials."""
        return int(self.snapshots.shape[0])

    @property
    def n_snapshots(self) -> int:
        """Snapshots per trial (24 in the paper)."""
        return int(self.snapshots.shape[1])

    @property
    def n_joints(self) -> int:
        """Joints per snapshot (7 for the PR2 arm)."""
        return int(self.snapshots.shape[2])

    @property
    def present(self) -> np.ndarray:
        """(n_trials, n_snapshots) bool: the snapshots that were taken (not NaN)."""
        return ~np.isnan(self.snapshots[:, :, 0])

    def __len__(self) -> int:
        return self.n_trials

    def __repr__(self) -> str:
        n_peel = int(np.sum(self.labels == "peel"))
        return (
            f"SnapshotDataset(n_trials={self.n_trials}, n_snapshots={self.n_snapshots}, "
            f"n_joints={self.n_joints}, peel={n_peel}, pulp={self.n_trials - n_peel}, "
            f"truth={self.truth is not None})"
        )

    def rows(
        self,
        feature_map: str | FeatureMap = "paper",
        feature_params: Mapping[str, Any] | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """All rows of every trial for a feature map, and which of them are usable.

        Args:
            feature_map: A feature-map name or instance; only its window and padding matter.
            feature_params: Parameters of a named feature map.

        Returns:
            ``(rows, valid)``: (n_trials, n_snapshots, window * n_joints + 1) rows and
            (n_trials, n_snapshots) bool, False where a snapshot in the window is missing.
        """
        fm = _resolve(feature_map, feature_params)
        return window_rows(self.snapshots, fm.window, fm.pad)

    def to_xy(
        self,
        feature_map: str | FeatureMap = "paper",
        feature_params: Mapping[str, Any] | None = None,
    ) -> XY:
        """The classifier rows of the usable snapshots, trial by trial, in time order.

        Rows whose window holds a missing snapshot are dropped, so ``rows[valid]`` of
        :meth:`rows` is ``X`` row for row.

        Args:
            feature_map: A feature-map name or instance (its window and padding are used).
            feature_params: Parameters of a named feature map.

        Returns:
            ``XY(X, y, groups, time_index)``.
        """
        rows, valid = self.rows(feature_map, feature_params)
        trial, k = np.nonzero(valid)
        return XY(
            X=rows[valid],
            y=self.labels[trial].copy(),
            groups=self.trial_ids[trial].copy(),
            time_index=k.astype(np.int64),
        )

    def subset(self, indices: npt.ArrayLike) -> SnapshotDataset:
        """A dataset of some trials (integer positions or a boolean mask over trials)."""
        idx = np.asarray(indices)
        if idx.dtype == bool:
            if idx.shape != (self.n_trials,):
                raise ShapeError(
                    f"indices as a mask must have shape ({self.n_trials},); got {idx.shape}"
                )
            idx = np.flatnonzero(idx)
        elif idx.dtype.kind not in "iu" or idx.ndim != 1:
            raise InvalidValueError(
                f"indices must be a 1-D array of int positions or a bool mask; got {describe(idx)}"
            )
        if idx.size and (idx.min() < -self.n_trials or idx.max() >= self.n_trials):
            raise InvalidValueError(
                f"indices must be in [0, {self.n_trials}); got {int(idx.min())}..{int(idx.max())}"
            )
        return SnapshotDataset(
            snapshots=self.snapshots[idx],
            labels=self.labels[idx],
            trial_ids=self.trial_ids[idx],
            truth=None if self.truth is None else self.truth[idx],
            outcomes=None if self.outcomes is None else self.outcomes[idx],
        )

    def summary_statistics(self) -> dict[str, SummaryStatistics]:
        """Mean and spread of the efforts over time per label (the paper's Figure 4).

        Returns:
            ``{"pulp": ..., "peel": ...}`` for the labels present; missing snapshots are
            left out of the statistics.
        """
        out: dict[str, SummaryStatistics] = {}
        present = self.present
        for label in ("pulp", "peel"):
            sel = self.labels == label
            if not sel.any():
                continue
            s = self.snapshots[sel]
            count = present[sel].sum(axis=0).astype(np.int64)
            total = np.where(np.isnan(s), 0.0, s).sum(axis=0)
            with np.errstate(invalid="ignore", divide="ignore"):
                mean = total / count[:, None]
                dev = np.where(np.isnan(s), 0.0, s - mean)
                std = np.sqrt((dev**2).sum(axis=0) / count[:, None])
            out[label] = SummaryStatistics(mean, std, count)
        return out

    @classmethod
    def from_records(cls, records: Iterable[Any]) -> SnapshotDataset:
        """Build a dataset from trial records (:class:`edgecut.trial.TrialRecord`).

        Each record needs ``.snapshots`` (24, 7), ``.label``, ``.seed`` and ``.outcome``.
        The ground truth is taken when every record has a ``.truth`` dict with per-tick
        ``"medium"`` codes and ``.snapshot_ticks`` (tick index of each snapshot, -1 where
        missing); otherwise the dataset has no truth.

        Raises:
            InvalidValueError: If there are no records or one lacks an attribute.
        """
        recs = list(records)
        if not recs:
            raise InvalidValueError("records must hold at least one trial record; got none")
        snaps, labels, ids, outcomes, truths = [], [], [], [], []
        have_truth = True
        for i, r in enumerate(recs):
            try:
                snaps.append(np.array(r.snapshots, dtype=np.float64))
                labels.append(str(r.label))
                ids.append(int(r.seed))
                outcomes.append(str(r.outcome))
            except AttributeError as exc:
                raise InvalidValueError(
                    f"records[{i}] must have .snapshots, .label, .seed and .outcome; {exc}"
                ) from None
            truth = getattr(r, "truth", None)
            ticks = getattr(r, "snapshot_ticks", None)
            if not truth or "medium" not in truth or ticks is None:
                have_truth = False
                continue
            medium = np.asarray(truth["medium"]).astype(np.int64)
            tk = np.asarray(ticks, dtype=np.int64)
            codes = np.where(tk >= 0, medium[np.clip(tk, 0, max(len(medium) - 1, 0))], -1)
            truths.append(codes)
        shapes = {s.shape for s in snaps}
        if len(shapes) != 1:
            raise ShapeError(f"records must all have snapshots of one shape; got {sorted(shapes)}")
        return cls(
            snapshots=np.stack(snaps),
            labels=np.array(labels),
            trial_ids=np.array(ids, dtype=np.int64),
            truth=np.stack(truths) if have_truth else None,
            outcomes=np.array(outcomes),
        )


def window_rows(
    snapshots: npt.ArrayLike, window: int, pad: str = "edge"
) -> tuple[np.ndarray, np.ndarray]:
    """Raw classifier rows for every snapshot of every trial.

    Row ``(i, t)`` is ``[s_{i,t-w+1}, ..., s_{i,t}, t]`` flattened. Before the first
    snapshot the window is padded with snapshot 0 (``pad="edge"``) or with zeros
    (``pad="zero"``).

    Args:
        snapshots: (n_trials, n_snapshots, n_joints) efforts [N·m] (NaN rows = missing).
        window: Snapshots per row, ``w >= 1``.
        pad: ``"edge"`` or ``"zero"``.

    Returns:
        ``(rows, valid)``: (n_trials, n_snapshots, w * n_joints + 1) and (n_trials,
        n_snapshots) bool, False where the window holds a missing snapshot.
    """
    s = as_array(snapshots, "snapshots", ndim=3)
    if pad not in PADS:
        raise InvalidValueError(f"pad must be one of {list(PADS)}; got {pad!r}")
    n, t, j = s.shape
    offsets = np.arange(-window + 1, 1)
    idx = np.arange(t)[:, None] + offsets[None, :]  # (t, w)
    gathered = s[:, np.clip(idx, 0, None), :]  # (n, t, w, j)
    if pad == "zero":
        gathered[:, idx < 0, :] = 0.0
    rows = np.concatenate(
        [
            gathered.reshape(n, t, window * j),
            np.broadcast_to(np.arange(t, dtype=np.float64)[None, :, None], (n, t, 1)),
        ],
        axis=2,
    )
    valid = np.isfinite(rows).all(axis=2)
    return rows, valid


# --------------------------------------------------------------------------------------
# feature maps
# --------------------------------------------------------------------------------------


def _check_time_index(time_index: npt.ArrayLike, n: int) -> np.ndarray:
    t = as_array(time_index, "time_index", shape=(n,))
    if not np.all(np.isfinite(t)) or not np.all(t == np.round(t)) or (t < 0).any():
        bad = t[~(np.isfinite(t) & (t == np.round(t)) & (t >= 0))][0]
        raise InvalidValueError(f"time_index must hold whole numbers >= 0; got {bad!r}")
    return t


class FeatureMap(ABC):
    """Turns raw rows (efforts over a window, time index) into classifier features.

    A feature map is fitted on the training rows only (inside the classifier's ``fit``,
    so cross-validation folds never see their validation trials' statistics).
    """

    name: ClassVar[str]
    """The registry name."""

    pad: str = "edge"
    """How a window is padded before the first snapshot (``"edge"`` or ``"zero"``)."""

    def __init__(self) -> None:
        self.n_joints_: int | None = None

    @property
    def window(self) -> int:
        """Snapshots per row (1 for the point-wise maps)."""
        return 1

    @property
    def fitted(self) -> bool:
        """Whether :meth:`fit` has run."""
        return self.n_joints_ is not None

    @abstractmethod
    def get_params(self) -> dict[str, Any]:
        """The constructor parameters (JSON-safe)."""

    @abstractmethod
    def n_features(self, n_joints: int) -> int:
        """Length of a feature vector for ``n_joints`` joints."""

    def fit(
        self, snapshots: npt.ArrayLike, time_index: npt.ArrayLike, labels: npt.ArrayLike
    ) -> FeatureMap:
        """Learn the map's statistics from training rows.

        Args:
            snapshots: (n, window, n_joints) efforts [N·m] (or (n, n_joints) when the
                window is 1), finite.
            time_index: (n,) whole numbers >= 0.
            labels: (n,) ``"peel"``/``"pulp"``.

        Returns:
            self.
        """
        e, t = self._check_rows(snapshots, time_index, fitting=True)
        y = np.asarray(labels).astype(str)
        if y.shape != (e.shape[0],):
            raise ShapeError(f"labels must have shape ({e.shape[0]},); got shape {y.shape}")
        self.n_joints_ = int(e.shape[2])
        self._fit(e, t, y)
        return self

    def _fit(self, efforts: np.ndarray, time_index: np.ndarray, labels: np.ndarray) -> None:  # noqa: B027
        """Fit hook: efforts (n, w, J), time_index (n,), labels (n,); nothing to learn here."""

    def transform(self, snapshots: npt.ArrayLike, time_index: npt.ArrayLike) -> np.ndarray:
        """Features of rows.

        Args:
            snapshots: (n, window, n_joints) efforts [N·m] (or (n, n_joints) when the
                window is 1).
            time_index: (n,) whole numbers >= 0.

        Returns:
            (n, n_features) features.
        """
        self._require_fitted()
        e, t = self._check_rows(snapshots, time_index, fitting=False)
        return self._transform(e, t)

    @abstractmethod
    def _transform(self, efforts: np.ndarray, time_index: np.ndarray) -> np.ndarray:
        """Transform hook: efforts (n, w, J), time_index (n,) -> (n, n_features)."""

    @abstractmethod
    def affine(self, time_index: int) -> tuple[np.ndarray, np.ndarray]:
        """The map as ``features = A @ x + c`` at a fixed time index.

        Args:
            time_index: A whole time index.

        Returns:
            ``(A, c)``: (n_features, window * n_joints) and (n_features,), where ``x`` is
            the flattened window of efforts (oldest first).
        """

    def to_dict(self) -> dict[str, Any]:
        """JSON-safe description: ``{"name", "params", "state"}``."""
        return {"name": self.name, "params": self.get_params(), "state": self._state()}

    def _state(self) -> dict[str, Any]:
        return {"n_joints": self.n_joints_}

    def _set_state(self, state: Mapping[str, Any]) -> None:
        nj = state.get("n_joints")
        self.n_joints_ = None if nj is None else int(nj)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> FeatureMap:
        """Rebuild a feature map from :meth:`to_dict` output (any registered kind).

        Raises:
            InvalidValueError: If the dictionary is not a feature map description.
            UnknownNameError: If its name is not registered.
        """
        if not isinstance(data, Mapping) or "name" not in data:
            raise InvalidValueError(
                f"a feature map description must be a dict with a 'name'; got {describe(data)}"
            )
        fm = make_feature_map(str(data["name"]), **dict(data.get("params") or {}))
        if cls is not FeatureMap and not isinstance(fm, cls):
            raise InvalidValueError(f"expected a {cls.name!r} feature map; got {fm.name!r}")
        try:
            fm._set_state(dict(data.get("state") or {}))
        except (KeyError, TypeError, ValueError) as exc:
            raise InvalidValueError(f"feature map {fm.name!r} state is malformed: {exc}") from None
        return fm

    def clone(self) -> FeatureMap:
        """An unfitted copy with the same parameters."""
        return make_feature_map(self.name, **self.get_params())

    def __sklearn_clone__(self) -> FeatureMap:
        return self.clone()

    def set_params(self, **params: Any) -> FeatureMap:
        """Change parameters (validated as in the constructor); forgets any fit."""
        fresh = make_feature_map(self.name, **{**self.get_params(), **params})
        self.__dict__.clear()
        self.__dict__.update(fresh.__dict__)
        return self

    def __repr__(self) -> str:
        args = ", ".join(f"{k}={v!r}" for k, v in self.get_params().items())
        return f"{type(self).__name__}({args})"

    def _require_fitted(self) -> None:
        if self.n_joints_ is None:
            from edgecut.exceptions import NotFittedError

            raise NotFittedError(f"feature map {self.name!r} is not fitted; call fit first")

    def _check_rows(
        self, snapshots: npt.ArrayLike, time_index: npt.ArrayLike, *, fitting: bool
    ) -> tuple[np.ndarray, np.ndarray]:
        e = as_array(snapshots, "snapshots")
        w = self.window
        if e.ndim == 2 and w == 1:
            e = e[:, None, :]
        if e.ndim != 3 or e.shape[1] != w:
            raise ShapeError(
                f"snapshots must have shape (n, {w}, n_joints)"
                + (" or (n, n_joints)" if w == 1 else "")
                + f" for feature map {self.name!r}; got shape {e.shape}"
            )
        if not fitting and e.shape[2] != self.n_joints_:
            raise ShapeError(
                f"snapshots must have {self.n_joints_} joints (the fitted number); got {e.shape[2]}"
            )
        if not np.all(np.isfinite(e)):
            raise InvalidValueError("snapshots must be finite (no NaN or Inf)")
        t = _check_time_index(time_index, e.shape[0])
        return e, t


class PaperFeatures(FeatureMap):
    """The paper's features: the efforts of the current snapshot and the time index.

    ``features = [e_1, ..., e_J, t]`` (8 values for 7 joints); the classifier pipeline
    standardises them.
    """

    name = "paper"

    def get_params(self) -> dict[str, Any]:
        """No parameters."""
        return {}

    def n_features(self, n_joints: int) -> int:
        """``n_joints + 1``."""
        return n_joints + 1

    def _transform(self, efforts: np.ndarray, time_index: np.ndarray) -> np.ndarray:
        return np.concatenate([efforts[:, 0, :], time_index[:, None]], axis=1)

    def affine(self, time_index: int) -> tuple[np.ndarray, np.ndarray]:
        """``A = [I; 0]``, ``c = [0, ..., 0, t]``."""
        self._require_fitted()
        j = int(self.n_joints_)  # type: ignore[arg-type]
        a = np.vstack([np.eye(j), np.zeros((1, j))])
        c = np.zeros(j + 1)
        c[-1] = float(time_index)
        return a, c


class ResidualFeatures(FeatureMap):
    """Efforts as residuals against the expected trace of a successful trial.

    At each time index ``t`` the fit takes the mean ``mu_t`` and standard deviation
    ``sigma_t`` (sample std, ``ddof=1``) of every joint's effort over the training rows
    labelled ``reference`` (``"pulp"``: the successful trials); the features are
    ``(e - mu_t) / sigma_t`` per joint, then ``t``. ``sigma_t`` is floored at ``min_std``
    [N·m] (a quantised sensor can read one value in every trial). A time index with
    fewer than two reference rows (every successful trial ended before it) borrows the
    statistics of the nearest time index that has them. A time index outside the trained
    range is refused.

    Args:
        reference: The label whose trials define the expected trace.
        min_std: Floor of ``sigma_t`` [N·m], > 0.
    """

    name = "residual"

    def __init__(self, reference: str = "pulp", min_std: float = 1e-3) -> None:
        super().__init__()
        if reference not in LABELS:
            raise InvalidValueError(f"reference must be one of {list(LABELS)}; got {reference!r}")
        self.reference = reference
        self.min_std = check_positive(min_std, "min_std")
        self.t0_: int = 0
        self.mean_: np.ndarray = np.zeros((0, 0))
        self.std_: np.ndarray = np.zeros((0, 0))

    def get_params(self) -> dict[str, Any]:
        """``reference`` and ``min_std``."""
        return {"reference": self.reference, "min_std": self.min_std}

    def n_features(self, n_joints: int) -> int:
        """``n_joints + 1``."""
        return n_joints + 1

    def _fit(self, efforts: np.ndarray, time_index: np.ndarray, labels: np.ndarray) -> None:
        e = efforts[:, 0, :]
        t = time_index.astype(np.int64)
        t0, t1 = int(t.min()), int(t.max())
        n_t, j = t1 - t0 + 1, e.shape[1]
        mean = np.full((n_t, j), np.nan)
        std = np.full((n_t, j), np.nan)
        ref = labels == self.reference
        for k in range(n_t):
            sel = ref & (t == t0 + k)
            if sel.sum() >= 2:
                mean[k] = e[sel].mean(axis=0)
                std[k] = e[sel].std(axis=0, ddof=1)
        have = np.flatnonzero(~np.isnan(mean[:, 0]))
        if have.size == 0:
            raise InvalidValueError(
                f"the residual feature map needs at least two {self.reference!r}-labelled "
                f"rows at some time index; got {int(ref.sum())} such rows in all"
            )
        for gap in np.flatnonzero(np.isnan(mean[:, 0])):
            nearest = have[np.argmin(np.abs(have - gap))]
            mean[gap], std[gap] = mean[nearest], std[nearest]
        self.t0_ = t0
        self.mean_ = mean
        self.std_ = np.maximum(std, self.min_std)

    def _index(self, time_index: np.ndarray) -> np.ndarray:
        k = time_index.astype(np.int64) - self.t0_
        bad = (k < 0) | (k >= self.mean_.shape[0])
        if bad.any():
            raise InvalidValueError(
                f"time_index must be in the trained range [{self.t0_}, "
                f"{self.t0_ + self.mean_.shape[0] - 1}]; got {int(time_index[bad][0])}"
            )
        return k

    def _transform(self, efforts: np.ndarray, time_index: np.ndarray) -> np.ndarray:
        k = self._index(time_index)
        z = (efforts[:, 0, :] - self.mean_[k]) / self.std_[k]
        return np.concatenate([z, time_index[:, None]], axis=1)

    def affine(self, time_index: int) -> tuple[np.ndarray, np.ndarray]:
        """``A = [diag(1 / sigma_t); 0]``, ``c = [-mu_t / sigma_t, t]``."""
        self._require_fitted()
        k = int(self._index(np.array([float(time_index)]))[0])
        inv = 1.0 / self.std_[k]
        a = np.vstack([np.diag(inv), np.zeros((1, inv.size))])
        c = np.concatenate([-self.mean_[k] * inv, [float(time_index)]])
        return a, c

    def _state(self) -> dict[str, Any]:
        return {
            "n_joints": self.n_joints_,
            "t0": self.t0_,
            "mean": self.mean_.tolist(),
            "std": self.std_.tolist(),
        }

    def _set_state(self, state: Mapping[str, Any]) -> None:
        super()._set_state(state)
        self.t0_ = int(state["t0"])
        self.mean_ = np.array(state["mean"], dtype=np.float64)
        self.std_ = np.array(state["std"], dtype=np.float64)
        nj = self.n_joints_
        if (
            self.mean_.ndim != 2
            or self.mean_.shape != self.std_.shape
            or (nj is not None and self.mean_.shape[1] != nj)
            or not np.all(self.std_ > 0)
        ):
            raise ValueError("mean and std must be (n_time, n_joints) with std > 0")


class WindowFeatures(FeatureMap):
    """A short window of past snapshots: the current one and the ``k`` before it.

    ``features = [e_{t-k}, ..., e_{t-1}, e_t, t]`` flattened, ``(k + 1) * J + 1`` values.
    Before the first snapshot the window is padded with snapshot 0 (``pad="edge"``, the
    default: the arm has not moved yet, so the first reading is the best guess of the
    ones before it) or with zeros (``pad="zero"``). In the control loop, either hand
    ``proba_one`` the (k + 1, J) window, or let :class:`~edgecut.medium.OnlineMedium`
    keep it.

    Args:
        k: Previous snapshots in the window, >= 0.
        pad: ``"edge"`` or ``"zero"``.
    """

    name = "window"

    def __init__(self, k: int = 2, pad: str = "edge") -> None:
        super().__init__()
        if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or k < 0:
            raise InvalidValueError(f"k must be an int >= 0; got {k!r}")
        if pad not in PADS:
            raise InvalidValueError(f"pad must be one of {list(PADS)}; got {pad!r}")
        self.k = int(k)
        self.pad = pad

    @property
    def window(self) -> int:
        """``k + 1``."""
        return self.k + 1

    def get_params(self) -> dict[str, Any]:
        """``k`` and ``pad``."""
        return {"k": self.k, "pad": self.pad}

    def n_features(self, n_joints: int) -> int:
        """``(k + 1) * n_joints + 1``."""
        return self.window * n_joints + 1

    def _transform(self, efforts: np.ndarray, time_index: np.ndarray) -> np.ndarray:
        n = efforts.shape[0]
        return np.concatenate([efforts.reshape(n, -1), time_index[:, None]], axis=1)

    def affine(self, time_index: int) -> tuple[np.ndarray, np.ndarray]:
        """``A = [I; 0]``, ``c = [0, ..., 0, t]``."""
        self._require_fitted()
        m = self.window * int(self.n_joints_)  # type: ignore[arg-type]
        a = np.vstack([np.eye(m), np.zeros((1, m))])
        c = np.zeros(m + 1)
        c[-1] = float(time_index)
        return a, c


FEATURE_MAPS: dict[str, type[FeatureMap]] = {
    "paper": PaperFeatures,
    "residual": ResidualFeatures,
    "window": WindowFeatures,
}
"""Feature maps by name."""


def make_feature_map(name: str, **params: Any) -> FeatureMap:
    """A new, unfitted feature map by registry name.

    Args:
        name: One of :data:`FEATURE_MAPS` (``"paper"``, ``"residual"``, ``"window"``).
        **params: Its constructor parameters.

    Raises:
        UnknownNameError: If the name is not registered (the valid names are listed).
        InvalidValueError: If a parameter is not one the map takes or is invalid.
    """
    cls = FEATURE_MAPS.get(name) if isinstance(name, str) else None
    if cls is None:
        raise UnknownNameError("feature map", name, FEATURE_MAPS)
    try:
        return cls(**params)
    except TypeError as exc:
        raise InvalidValueError(
            f"feature map {name!r} parameters {sorted(params)}: {exc}"
        ) from None


def _resolve(feature_map: str | FeatureMap, feature_params: Mapping[str, Any] | None) -> FeatureMap:
    if isinstance(feature_map, FeatureMap):
        if feature_params:
            raise InvalidValueError(
                "feature_params must be empty when feature_map is an instance; got "
                f"{dict(feature_params)}"
            )
        return feature_map
    return make_feature_map(feature_map, **dict(feature_params or {}))
