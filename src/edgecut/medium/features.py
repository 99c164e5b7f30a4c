"""The feature maps of the medium classifier and their registry.

A feature map turns the classifier's raw rows (:mod:`edgecut.medium.rows`: the efforts of
a window of snapshots and the time index) into the features of the logistic model.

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
from collections.abc import Mapping
from typing import Any, ClassVar

import numpy as np
import numpy.typing as npt

from edgecut._validation import as_array, check_positive, describe
from edgecut.exceptions import InvalidValueError, NotFittedError, ShapeError, UnknownNameError
from edgecut.media import MEDIUM_NAMES
from edgecut.medium.rows import LABELS, PADS

__all__ = [
    "FEATURE_MAPS",
    "MEDIUM_NAMES",
    "FeatureMap",
    "PaperFeatures",
    "ResidualFeatures",
    "WindowFeatures",
    "make_feature_map",
]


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
