r"""Where along the path a fruit's peel made the law back off: a floor for its next segments.

Every segment of one fruit is cut along the same demonstrated path, the fruit turned to
bring the next wedge to the knife, so the fruit's centre, radius and peel are where they
were for the last segment, and only the boundary's irregularity turns with it
(docs/simulator.md). Where the peel came close to one segment's path it comes close to the
next one's at about the same phase. What the arm knows of that is its own corrections: the
offset along the boundary normal (positive toward the fruit's centre) at which the law held
the blade, which rises where the law sensed the peel and backed off.

:class:`TouchMap` keeps, on a grid of phases, the **envelope** of those offsets over the
fruit's segments so far, looking ahead by ``lead``:

.. math::  e_k(\phi) = \max\{\, s_k(\psi) : \phi \le \psi \le \phi + \text{lead} \,\},
           \qquad F(\phi) = \min\bigl(c,\ \max_k \text{scale}\cdot e_k(\phi)\bigr)

with :math:`s_k` segment ``k``'s offsets and :math:`c` the ``cap``. The next segment's law
is kept at least :math:`F(\phi)` toward the centre: already backed off, by the time it gets
there, where an earlier segment had to back off after the fact. The look-ahead is the
law's own lag: it backs off after it senses the peel, so its largest offset comes after
the touch.

Why an envelope, and not a mean profile of the offsets (the corridor of
:class:`~edgecut.control.memory.FruitMemory`): a segment pushed a millimetre toward the
centre reaches the peel later and more gently, the efforts no longer tell the touch from
the pulp, and the law does not back off at all (docs/control.md measured it on world-01:
fruit 20's second segment). A floor where the last segment had to go far keeps the edge
away from the peel rather than softening its touch.

Nothing here reads ground truth: the input is the law's own offsets, as commanded.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
import numpy.typing as npt

from edgecut._validation import check_in_range, check_positive
from edgecut.exceptions import InvalidValueError, ShapeError

__all__ = ["TouchMap"]


class TouchMap:
    """The envelope of a fruit's back-offs, by phase, as a floor for its next segment.

    Args:
        cells: Grid cells over the phase ``[0, 1]`` (the floor is constant in each).
        lead: How far ahead (phase) each cell's envelope looks.
        scale: The fraction of the envelope kept as the floor.
        cap: Largest floor (m); at most the law's gain.

    Raises:
        InvalidValueError: If a setting is out of range, naming it.
    """

    def __init__(
        self, cells: int = 50, lead: float = 0.1, scale: float = 0.8, cap: float = 0.008
    ) -> None:
        if isinstance(cells, bool) or not isinstance(cells, int):
            raise InvalidValueError(f"cells must be an int in 1..1000; got {cells!r}")
        self.cells = int(check_in_range(cells, "cells", 1, 1000))
        self.lead = check_in_range(lead, "lead", 0.0, 1.0)
        self.scale = check_in_range(scale, "scale", 0.0, 1.0)
        self.cap = check_positive(cap, "cap", allow_zero=True)
        self.floor = np.zeros(self.cells)
        self._floor: list[float] = [0.0] * self.cells  # the per-tick lookup, in floats

    def reset(self) -> None:
        """A new fruit: no floor."""
        self.floor = np.zeros(self.cells)
        self._floor = [0.0] * self.cells

    def at(self, phase: float) -> float:
        """The floor (m) at ``phase``; ``-inf`` where it is 0 (no floor: the law is free).

        Scalar arithmetic: the per-tick path.
        """
        k = int(phase * self.cells)
        v = self._floor[min(max(k, 0), self.cells - 1)]
        return v if v > 0.0 else -math.inf

    def envelope(self, phase: npt.ArrayLike, offset: npt.ArrayLike) -> np.ndarray:
        """(cells,): one segment's look-ahead envelope of ``offset`` over ``phase``.

        A cell with no finite offset in its window gets 0 (nothing seen there).

        Raises:
            ShapeError: If ``phase`` and ``offset`` are not (m,) arrays of one length.
        """
        p = np.asarray(phase, dtype=np.float64)
        s = np.asarray(offset, dtype=np.float64)
        if p.shape != s.shape or p.ndim != 1:
            raise ShapeError(
                f"phase and offset must be (m,) arrays of one length; got {p.shape} and {s.shape}"
            )
        keep = np.isfinite(p) & np.isfinite(s)
        p, s = p[keep], s[keep]
        start = np.arange(self.cells) / self.cells
        out = np.zeros(self.cells)
        for k, lo in enumerate(start):
            window = (p >= lo) & (p <= lo + 1.0 / self.cells + self.lead)
            if window.any():
                out[k] = max(float(s[window].max()), 0.0)
        return out

    def add(self, phase: npt.ArrayLike, offset: npt.ArrayLike) -> None:
        """Fold one segment's offsets in: the floor rises to ``scale`` times its envelope."""
        new = np.minimum(self.scale * self.envelope(phase, offset), self.cap)
        self._set(np.maximum(self.floor, new))

    def push(self, phase: float, step: float) -> None:
        """Where a segment stuck: the cells over the ``lead`` before ``phase`` rise by ``step``.

        Each rises to the largest floor over that stretch plus ``step`` (within ``cap``):
        the offsets there were not enough.
        """
        phase = check_in_range(phase, "phase", 0.0, 1.0)
        step = check_positive(step, "step", allow_zero=True)
        start = np.arange(self.cells) / self.cells
        window = (start + 1.0 / self.cells >= phase - self.lead) & (start <= phase)
        if not window.any():
            return
        floor = self.floor.copy()
        floor[window] = np.maximum(floor[window], min(floor[window].max() + step, self.cap))
        self._set(floor)

    def _set(self, floor: np.ndarray) -> None:
        self.floor = floor
        self._floor = [float(v) for v in floor]

    def to_dict(self) -> dict[str, Any]:
        """The floor (JSON-safe)."""
        return {"floor": self.floor.tolist()}

    def load(self, state: dict[str, Any]) -> None:
        """Take up :meth:`to_dict`'s state.

        Raises:
            InvalidValueError: If ``floor`` is missing, of the wrong length, not finite or
                outside ``[0, cap]``.
        """
        raw: Sequence[float] | None = state.get("floor") if isinstance(state, dict) else None
        try:
            floor = np.asarray(raw, dtype=np.float64)
        except (TypeError, ValueError):
            floor = np.asarray([math.nan])
        if (
            raw is None
            or floor.shape != (self.cells,)
            or not np.all(np.isfinite(floor))
            or np.any(floor < 0.0)
            or np.any(floor > self.cap + 1e-12)
        ):
            raise InvalidValueError(
                f"touch map floor must be {self.cells} numbers in [0, {self.cap}]; got {raw!r:.80}"
            )
        self._set(floor)
