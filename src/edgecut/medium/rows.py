"""The classifier's raw input row: its layout, the class labels and :func:`window_rows`.

The classifier's raw input row
------------------------------
Every feature map reads the same kind of row, ``x = [e_{t-w+1}, ..., e_{t-1}, e_t, t]``:
the efforts [N·m] of the current snapshot and of the ``w - 1`` snapshots before it, oldest
first, flattened, followed by the time index ``t``. ``w`` is the map's
:attr:`~edgecut.medium.features.FeatureMap.window` (1 for ``"paper"`` and ``"residual"``,
``k + 1`` for ``"window"``), so a row has ``w * n_joints + 1`` columns; with the paper's
map and 7 joints, the paper's 8 values. :func:`window_rows` (and
:meth:`~edgecut.medium.SnapshotDataset.to_xy`) builds these rows;
:class:`~edgecut.medium.MediumClassifier` takes them as its ``X``.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from edgecut._validation import as_array
from edgecut.exceptions import InvalidValueError

__all__ = ["LABELS", "PADS", "window_rows"]

LABELS = ("peel", "pulp")
"""The two class names, in the order of ``classes_`` (sorted)."""

PADS = ("edge", "zero")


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
