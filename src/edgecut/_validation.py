"""Input checks shared by every module.

Each helper turns user input into a float64 array (a copy: arrays handed in are never
mutated) or raises an :class:`~edgecut.exceptions.EdgecutError` whose message names the
argument, what was expected and what came. Nothing raises from deep inside numpy.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
import numpy.typing as npt

from edgecut.exceptions import InvalidValueError, ShapeError

__all__ = [
    "as_array",
    "as_finite_array",
    "check_positive",
    "check_in_range",
    "describe",
]


def describe(value: Any) -> str:
    """A short description of a value for an error message."""
    if isinstance(value, np.ndarray):
        return f"array of shape {value.shape} and dtype {value.dtype}"
    if isinstance(value, (list, tuple)):
        return f"{type(value).__name__} of length {len(value)}"
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def as_array(
    value: npt.ArrayLike,
    name: str,
    *,
    shape: Sequence[int | None] | None = None,
    ndim: int | None = None,
) -> np.ndarray:
    """Convert ``value`` to a float64 array (always a copy) and check its shape.

    Args:
        value: Anything numpy can turn into a numeric array.
        name: The parameter name used in error messages.
        shape: Expected shape; ``None`` entries match any size.
        ndim: Expected number of dimensions (ignored when ``shape`` is given).

    Returns:
        A new float64 array.

    Raises:
        InvalidValueError: If ``value`` is not numeric.
        ShapeError: If the shape does not match.
    """
    try:
        arr = np.array(value, dtype=np.float64, copy=True)
    except (TypeError, ValueError) as exc:
        raise InvalidValueError(
            f"{name} must be a numeric array; got {describe(value)} ({exc})"
        ) from None
    if shape is not None:
        expected = "(" + ", ".join("n" if s is None else str(s) for s in shape) + ")"
        if len(shape) == 1:
            expected = expected[:-1] + ",)"
        if arr.ndim != len(shape) or any(
            s is not None and s != a for s, a in zip(shape, arr.shape, strict=True)
        ):
            raise ShapeError(f"{name} must have shape {expected}; got shape {arr.shape}")
    elif ndim is not None and arr.ndim != ndim:
        raise ShapeError(f"{name} must be {ndim}-dimensional; got shape {arr.shape}")
    return arr


def as_finite_array(
    value: npt.ArrayLike,
    name: str,
    *,
    shape: Sequence[int | None] | None = None,
    ndim: int | None = None,
) -> np.ndarray:
    """Like :func:`as_array`, and also refuse NaN and Inf, saying where the first one is."""
    arr = as_array(value, name, shape=shape, ndim=ndim)
    # A finite sum proves every element finite (NaN and Inf propagate through a sum), at a
    # fraction of isfinite's cost on the small arrays of the control loop; a sum that
    # overflowed on huge finite values falls through to the exact check.
    if not math.isfinite(arr.sum()) and not np.all(np.isfinite(arr)):
        bad = np.argwhere(~np.isfinite(arr))[0]
        where = tuple(int(i) for i in bad)
        raise InvalidValueError(
            f"{name} must be finite (no NaN or Inf); got {arr[where] if where else arr} "
            f"at index {where if len(where) != 1 else where[0]}"
        )
    return arr


def check_positive(value: float, name: str, *, allow_zero: bool = False) -> float:
    """Return ``value`` as a float if it is finite and > 0 (or >= 0); raise otherwise."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InvalidValueError(f"{name} must be a number; got {describe(value)}") from None
    ok = math.isfinite(v) and (v >= 0.0 if allow_zero else v > 0.0)
    if not ok:
        bound = ">= 0" if allow_zero else "> 0"
        raise InvalidValueError(f"{name} must be finite and {bound}; got {value!r}")
    return v


def check_in_range(value: float, name: str, low: float, high: float) -> float:
    """Return ``value`` as a float if ``low <= value <= high``; raise otherwise."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InvalidValueError(f"{name} must be a number; got {describe(value)}") from None
    if not (math.isfinite(v) and low <= v <= high):
        raise InvalidValueError(f"{name} must be in [{low}, {high}]; got {value!r}")
    return v
