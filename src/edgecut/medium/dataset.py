"""The snapshot dataset of the medium classifier.

A trial of the nominal path yields :data:`N_SNAPSHOTS` (24) snapshots of the arm's joint
efforts, one at the end of each path segment; the time index of snapshot ``k`` is ``k``.
:class:`SnapshotDataset` holds many such trials with the paper's per-trial label
(``"peel"`` for a trial that got stuck in the peel, ``"pulp"`` otherwise) and, from the
simulator, the per-snapshot ground truth of the medium at the blade.
:meth:`SnapshotDataset.to_xy` turns it into the classifier's raw rows
(:mod:`edgecut.medium.rows`) for a feature map (:mod:`edgecut.medium.features`).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
import numpy.typing as npt

from edgecut._validation import as_array, describe
from edgecut.exceptions import InvalidValueError, ShapeError
from edgecut.media import MEDIUM_NAMES
from edgecut.medium.features import FeatureMap, make_feature_map
from edgecut.medium.rows import LABELS, window_rows

__all__ = [
    "MISSING",
    "N_SNAPSHOTS",
    "XY",
    "SnapshotDataset",
    "SummaryStatistics",
]

N_SNAPSHOTS = 24
"""Snapshots per trial in the paper (one per segment of the nominal path)."""

MISSING = ""
"""Ground truth of a snapshot that was never taken (the trial ended first)."""


class XY(NamedTuple):
    """The rows of a dataset for a feature map (see :mod:`edgecut.medium.rows`).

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


def _resolve(feature_map: str | FeatureMap, feature_params: Mapping[str, Any] | None) -> FeatureMap:
    if isinstance(feature_map, FeatureMap):
        if feature_params:
            raise InvalidValueError(
                "feature_params must be empty when feature_map is an instance; got "
                f"{dict(feature_params)}"
            )
        return feature_map
    return make_feature_map(feature_map, **dict(feature_params or {}))
