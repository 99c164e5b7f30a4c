r"""The controller with memory: ``robust`` steered by what the fruit's earlier segments showed.

A person scooping a grapefruit does not cut its fourth segment as if it were the first.
:class:`FruitMemory` wraps the ``robust`` controller (:data:`~edgecut.control.registry.ROBUST`,
unchanged within a segment) and keeps, from segment to segment of one fruit, a
:class:`~edgecut.control.boundary_belief.BoundaryBelief`: where along the path the boundary
runs, as a profile of a few coefficients. Between segments (never during one, so the
per-tick cost is ``robust``'s plus one addition):

* **measure**: the offsets along the boundary normal at which the blade was held at each
  correction of the segment just cut (the wrapped law's output plus the feedforward, what
  the arm was commanded; read from its own corrections, never from the simulator) are
  fitted with :func:`~edgecut.control.boundary_belief.fit_profile`, and the coefficients
  folded into the belief;
* **the outcome** a person reports moves a margin: ``stuck_in_peel`` adds ``stuck_step``
  (the blade went too near the peel for this fruit), ``segment_torn`` takes off
  ``torn_step`` (too far inside), within ``[0, max_margin]``;
* **plan** the next segment: a feedforward offset :math:`f(\phi) = \hat b(\phi) + z\,\sigma(\phi)
  + m` along the boundary normal, the predicted profile's mean, ``caution`` :math:`z` times
  its standard deviation and the margin :math:`m`, added to the wrapped law's correction
  and clamped with it to the gain (and the end cap over the path's end). A fruit's first
  segment has no measurement: its feedforward is zero (``prior_mean`` zero) and the
  controller is ``robust`` to the bit (``tests/test_memory.py``).

Its state (the belief's sums, the margin) is :meth:`FruitMemory.memory_state`, stored with
each segment's trial, so a campaign resumes mid-fruit (:class:`edgecut.trial.Remembering`).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from edgecut._validation import check_in_range, check_positive
from edgecut.control.boundary_belief import BoundaryBelief, basis, fit_profile
from edgecut.control.feedback import UncertaintyFeedback
from edgecut.exceptions import InvalidValueError
from edgecut.robot.base import RobotState

__all__ = ["FruitMemory", "MemoryGains"]

OUTCOMES = ("success", "stuck_in_peel", "segment_torn", "aborted", "unknown")
"""The outcomes ``end_segment`` takes (``"unknown"``: nobody said)."""


@dataclass(frozen=True)
class MemoryGains:
    """The memory's settings (SI units). See the module docstring.

    Attributes:
        n_coef: Coefficients of the boundary profile (1: an offset; 2: and a tilt; 3: and a
            bow).
        prior_std: Prior standard deviation (m) of each of the fruit's coefficients.
        segment_std: Standard deviation (m) of a segment's own deviation from its fruit's
            profile, the measurement's noise included.
        caution: ``z``: the feedforward keeps the blade ``z`` predictive standard deviations
            toward the fruit's centre from the predicted profile.
        stuck_step: Margin (m) added after a segment reported stuck in the peel.
        torn_step: Margin (m) taken off after a segment reported torn.
        max_margin: Largest margin (m).
        from_phase: Corrections before this phase are left out of the measurement (the
            entry, where the law's floor and not the boundary sets the offset).
    """

    n_coef: int = 2
    prior_std: float = 0.004
    segment_std: float = 0.002
    caution: float = 0.0
    stuck_step: float = 0.001
    torn_step: float = 0.001
    max_margin: float = 0.004
    from_phase: float = 0.15

    def __post_init__(self) -> None:
        if isinstance(self.n_coef, bool) or not isinstance(self.n_coef, int):
            raise InvalidValueError(f"n_coef must be an int in 1..4; got {self.n_coef!r}")
        check_in_range(self.n_coef, "n_coef", 1, 4)
        for name in ("prior_std", "segment_std"):
            object.__setattr__(self, name, check_positive(getattr(self, name), name))
        for name in ("caution", "stuck_step", "torn_step", "max_margin"):
            value = check_positive(getattr(self, name), name, allow_zero=True)
            object.__setattr__(self, name, value)
        object.__setattr__(self, "from_phase", check_in_range(self.from_phase, "from_phase", 0, 1))

    def to_dict(self) -> dict[str, Any]:
        """JSON-safe fields."""
        return asdict(self)


class FruitMemory:
    """``inner`` (a :class:`UncertaintyFeedback`) with a memory of the fruit's segments.

    Implements :class:`edgecut.trial.Correction`, its entry, abort and events
    capabilities (``inner``'s), and :class:`edgecut.trial.Remembering`.

    Args:
        inner: The law run within each segment (``robust``'s).
        gains: The memory's settings.
        name: Name recorded in trial records.

    Raises:
        InvalidValueError: If ``inner`` is not an :class:`UncertaintyFeedback`.
    """

    def __init__(
        self, inner: UncertaintyFeedback, gains: MemoryGains | None = None, name: str = "memory"
    ) -> None:
        if not isinstance(inner, UncertaintyFeedback):
            raise InvalidValueError(
                f"inner must be an UncertaintyFeedback; got {type(inner).__name__}"
            )
        self.inner = inner
        self.gains = MemoryGains() if gains is None else gains
        self.name = name
        g = self.gains
        self.belief = BoundaryBelief([g.prior_std] * g.n_coef, [g.segment_std] * g.n_coef)
        self.margin = 0.0
        self._plan = np.zeros(g.n_coef)  # the feedforward's coefficients this segment
        self._trace: list[tuple[float, float]] = []
        self.reset()

    # ------------------------------------------------------------- within a segment
    def reset(self) -> None:
        """Start a segment: the wrapped law's reset; the memory is kept."""
        self.inner.reset()
        self._trace = []

    def _feedforward(self, phase: float) -> float:
        if not self._plan.any():
            return 0.0
        return float(basis(phase, self.gains.n_coef)[0] @ self._plan)

    def _limit(self, phase: float) -> float:
        gain = self.inner.schedule.gain
        pi = self.inner.pi
        if pi is not None and phase >= pi.end_phase:
            return min(pi.end_cap, gain)
        return gain

    def correct(
        self, time_index: int, phase: float, state: RobotState, nominal: np.ndarray
    ) -> tuple[np.ndarray, float]:
        """The wrapped law's correction plus the plan's feedforward, clamped to the gain."""
        offset, p = self.inner.correct(time_index, phase, state, nominal)
        ff = self._feedforward(float(phase))
        if ff != 0.0:
            d = self.inner.direction(float(phase), state, nominal)
            s = float(offset @ d) + ff
            lim = self._limit(float(phase))
            s_clamped = min(max(s, -lim), lim)
            offset = offset + (s_clamped - float(offset @ d)) * d
        if float(phase) >= self.gains.from_phase:
            d = self.inner.direction(float(phase), state, nominal)
            s_total = float(offset @ d)
            if math.isfinite(s_total):
                self._trace.append((float(phase), s_total))
        return offset, p

    def entry_offset(self, state: RobotState, start: np.ndarray) -> np.ndarray | None:
        """The wrapped law's entry offset plus the feedforward at the path's start."""
        entry = self.inner.entry_offset(state, start)
        ff = self._feedforward(0.0)
        if ff == 0.0:
            return entry
        d = self.inner.direction(0.0, state, np.asarray(start, dtype=np.float64))
        base = np.zeros(3) if entry is None else entry
        s = min(max(float(base @ d) + ff, -self.inner.schedule.gain), self.inner.schedule.gain)
        return base + (s - float(base @ d)) * d

    @property
    def abort_reason(self) -> str | None:
        """The wrapped law's."""
        return self.inner.abort_reason

    @property
    def events(self) -> list[dict[str, Any]]:
        """The wrapped law's events."""
        return self.inner.events

    # ------------------------------------------------------------- between segments
    def begin_fruit(self) -> None:
        """A new fruit: the prior, no margin, no feedforward."""
        self.belief.reset()
        self.margin = 0.0
        self._plan = np.zeros(self.gains.n_coef)

    def end_segment(self, outcome: str) -> None:
        """Fold the segment's corrections and its outcome in; plan the next segment.

        Raises:
            InvalidValueError: If ``outcome`` is not one of :data:`OUTCOMES`.
        """
        if outcome not in OUTCOMES:
            raise InvalidValueError(
                f"outcome must be one of {', '.join(OUTCOMES)}; got {outcome!r}"
            )
        g = self.gains
        if self._trace:
            phase, s = np.array(self._trace).T
            measured = fit_profile(phase, s, g.n_coef)
            if measured is not None:
                self.belief.add(measured)
        if outcome == "stuck_in_peel":
            self.margin = min(self.margin + g.stuck_step, g.max_margin)
        elif outcome == "segment_torn":
            self.margin = max(self.margin - g.torn_step, 0.0)
        self._replan()

    def _replan(self) -> None:
        g = self.gains
        if self.belief.n_segments == 0 and self.margin == 0.0:
            self._plan = np.zeros(g.n_coef)
            return
        mean, _ = self.belief.posterior()
        plan = mean.copy()
        if g.caution > 0.0 or self.margin > 0.0:  # a constant shift: the P_0 coefficient
            _, std = self.belief.predict(np.linspace(0.0, 1.0, 11))
            plan[0] += g.caution * float(std.mean()) + self.margin
        self._plan = plan

    def memory_state(self) -> dict[str, Any]:
        """The belief's sums and the margin (JSON-safe)."""
        return {"belief": self.belief.to_dict(), "margin": float(self.margin)}

    def load_memory(self, state: dict[str, Any]) -> None:
        """Take up :meth:`memory_state`'s state and plan the segment from it.

        Raises:
            InvalidValueError: If a key is missing or of the wrong kind, naming it.
        """
        if not isinstance(state, dict) or "belief" not in state or "margin" not in state:
            raise InvalidValueError(
                f"memory must be an object with belief and margin; got {state!r:.80}"
            )
        margin = state["margin"]
        if isinstance(margin, bool) or not isinstance(margin, (int, float)):
            raise InvalidValueError(f"memory margin must be a number; got {margin!r}")
        self.belief.load(state["belief"])
        self.margin = check_in_range(float(margin), "memory margin", 0.0, self.gains.max_margin)
        self._replan()

    def to_dict(self) -> dict[str, Any]:
        """JSON-safe description: the wrapped law's and the memory's settings."""
        return {"name": self.name, "inner": self.inner.to_dict(), "memory": self.gains.to_dict()}
