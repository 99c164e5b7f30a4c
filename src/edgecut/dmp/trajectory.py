"""The result of a DMP rollout: :class:`Trajectory`, sampled times, poses and derivatives."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from edgecut.exceptions import ShapeError

__all__ = ["Trajectory"]


@dataclass(frozen=True)
class Trajectory:
    """A sampled trajectory; all arrays are read-only float64 copies.

    Attributes:
        t: Sample times [s], shape (T,), starting at 0.
        y: Positions, shape (T, n_dims) for :class:`DMP`; poses
            ``[x, y, z, qw, qx, qy, qz]`` [m, unit quaternion], shape (T, 7), for
            :class:`CartesianDMP`.
        yd: Velocities [m/s], shape (T, n_dims); for :class:`CartesianDMP` shape (T, 6),
            linear velocity then angular velocity [rad/s] in the world frame.
        ydd: Accelerations [m/s^2], shape (T, n_dims); for :class:`CartesianDMP` shape
            (T, 6), linear then angular acceleration [rad/s^2].
    """

    t: np.ndarray
    y: np.ndarray
    yd: np.ndarray
    ydd: np.ndarray

    def __post_init__(self) -> None:
        for name in ("t", "y", "yd", "ydd"):
            arr = np.array(getattr(self, name), dtype=np.float64, copy=True)
            arr.flags.writeable = False
            object.__setattr__(self, name, arr)
        n = self.t.shape[0]
        for name in ("y", "yd", "ydd"):
            if getattr(self, name).shape[0] != n:
                raise ShapeError(
                    f"Trajectory.{name} must have {n} rows like t; "
                    f"got shape {getattr(self, name).shape}"
                )
