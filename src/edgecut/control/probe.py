r"""A deliberate probe: a short sideways touch with the flat, and the wall it finds.

In the first half of the scoop the blade's flat lies along the boundary, and the
correction's direction :math:`d` (toward the fruit's centre) is its side normal: ``robust``'s
is the side normal to 1e-2 at every decision checked on world-01. A flat pushed sideways
against the albedo meets a wall (docs/simulator.md, the tissue law's crush strength), so a
touch is safe where an edge-first entry is not, and the arm feels it: the force along
:math:`d` estimated from the efforts (:func:`~edgecut.control.force.jacobian_force_estimate`)
rises as the arm's servo is wound up against the wall.

:class:`FlatProbe` wraps ``robust`` (an :class:`~edgecut.control.UncertaintyFeedback`; in
paper mode, one decision a segment of the path). At each decision of
:attr:`ProbeGains.decisions` it commands, instead of the law's correction, the last offset
moved ``depth`` :math:`\delta` toward the peel; at the next decision it reads the force's rise
:math:`\Delta F` along :math:`d` and inverts the touch's model

.. math::  \Delta F = F_0 + k\,\max(D + \delta,\ 0)

for :math:`D`, the signed distance (m, negative in the pulp) of the edge to the wall before
the push (:func:`wall_distance`; it knows :math:`D` only within :math:`[-\delta, 0]`). With
the defaults, :math:`k` = 1795 N/m and :math:`F_0` = 0.74 N, measured in the simulator on
world-01 (``python scripts/flat_probe.py``: 568 touches of 120 segments against the edge's
true distance; the estimate's error 0.60 mm sd, 0.31 mm median absolute). :math:`k` is the
arm's servo stiffness along :math:`d` over one decision, a property of the arm and its
controller, not of the fruit: a real arm's is measured by pushing the flat on a rigid block.

The wall found is used as a **floor**: over the ``hold`` decisions after the touch, the
law's offset along :math:`d` is kept at least the wall's plus ``margin`` (the law's
integrator too, :meth:`~edgecut.control.UncertaintyFeedback.clamp_state`), never above what
the law itself may take there (:func:`offset_limit`: its gain, and its end-of-path cap).
With ``remember`` the walls of a fruit's earlier segments floor the later segments before
their own touch (:class:`edgecut.trial.Remembering`: the walls are the memory, stored with
each segment's trial).

What it is worth, measured (docs/control.md, "A deliberate probe"): little. It is here,
off the scenario's default, because issue 29 asked for it and the measurement needed it.
A non-finite force skips the reading (no floor); no NaN reaches a command.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from edgecut._validation import check_positive
from edgecut.control.feedback import UncertaintyFeedback
from edgecut.control.wrapped import WrappedFeedback
from edgecut.exceptions import InvalidValueError
from edgecut.robot.base import RobotState

__all__ = ["FlatProbe", "ProbeGains", "offset_limit", "wall_distance"]


@dataclass(frozen=True)
class ProbeGains:
    """The probe's settings (SI units). See the module docstring.

    Attributes:
        decisions: The decisions (1..22 of the classifier's time index 0..23) at which to
            touch: a touch moves the previous decision's offset and is read at the next.
        depth: ``δ``: how far (m) the flat is pushed toward the peel.
        stiffness: ``k``: the force's rise (N/m) per metre the servo is wound up against
            the wall over one decision.
        free_force: ``F_0``: the force's rise (N) of a push that meets no wall.
        margin: The floor keeps the edge this far (m) off the wall found.
        remember: Floor a fruit's later segments by its earlier segments' walls until
            their own touch.
        floor: Use the walls found as floors at all; ``False`` only touches and reads
            (the probe's calibration, ``scripts/flat_probe.py``).
        blind: At the reading (the decision after a touch) hold the last offset, floored,
            and keep the snapshot from the law: the wall's push on the flat would read as
            a blade in the peel to the contact-aware belief.
        hold: The decisions after a touch over which its wall floors the law (the wall's
            offset from the nominal path changes by millimetres along the path: a floor
            held to the segment's end tears it).
    """

    decisions: tuple[int, ...] = (10,)
    depth: float = 0.004
    stiffness: float = 1795.0
    free_force: float = 0.74
    margin: float = 0.001
    remember: bool = True
    floor: bool = True
    blind: bool = True
    hold: int = 3

    def __post_init__(self) -> None:
        decisions = tuple(self.decisions)
        if not decisions or any(
            isinstance(j, bool) or not isinstance(j, int) or not 1 <= j < 23 for j in decisions
        ):
            raise InvalidValueError(
                f"decisions must be ints in 1..22 (a touch moves the previous decision's "
                f"offset and is read at the next one); "
                f"got {self.decisions!r}"
            )
        object.__setattr__(self, "decisions", tuple(sorted(set(decisions))))
        for name in ("depth", "stiffness"):
            object.__setattr__(self, name, check_positive(getattr(self, name), name))
        for name in ("free_force", "margin"):
            value = check_positive(getattr(self, name), name, allow_zero=True)
            object.__setattr__(self, name, value)
        if isinstance(self.hold, bool) or not isinstance(self.hold, int) or self.hold < 0:
            raise InvalidValueError(f"hold must be an int >= 0; got {self.hold!r}")
        for name in ("remember", "floor", "blind"):
            if not isinstance(getattr(self, name), bool):
                value = getattr(self, name)
                raise InvalidValueError(f"{name} must be true or false; got {value!r}")

    def to_dict(self) -> dict[str, Any]:
        """JSON-safe fields."""
        d = asdict(self)
        d["decisions"] = list(self.decisions)
        return d


def offset_limit(inner: UncertaintyFeedback, phase: float) -> float:
    """The largest offset (m) the law itself may take at ``phase``.

    Its gain, and its PI gains' end-of-path cap from ``end_phase`` on (a floor above it
    would end the path past the goal tolerance).
    """
    gain = float(inner.schedule.gain)
    pi = inner.pi
    if pi is not None and phase >= pi.end_phase:
        return min(float(pi.end_cap), gain)
    return gain


def wall_distance(force_rise: float, gains: ProbeGains) -> float:
    """``D``: the edge's signed distance (m) to the wall before the push, from ``ΔF`` (N).

    The inverse of ``ΔF = F_0 + k max(D + δ, 0)``, clipped to ``[-δ, 0]``: ``-δ`` when the
    push met no wall, 0 when the edge was at it (or in it). ``nan`` for a non-finite rise.
    """
    if not math.isfinite(force_rise):
        return math.nan
    d = (force_rise - gains.free_force) / gains.stiffness - gains.depth
    return min(max(d, -gains.depth), 0.0)


class FlatProbe(WrappedFeedback):
    """``inner`` (``robust``) with deliberate touches of the flat and the floor they give.

    Implements :class:`edgecut.trial.Correction`, its entry, abort and events capabilities
    (``inner``'s), and :class:`edgecut.trial.Remembering`.

    Args:
        inner: The law run between touches.
        force: The force estimate (N, root frame) from a :class:`RobotState`.
        gains: The probe's settings.
        name: Name recorded in trial records.

    Raises:
        InvalidValueError: If ``inner`` is not an :class:`UncertaintyFeedback`.
    """

    def __init__(
        self,
        inner: UncertaintyFeedback,
        force: Callable[[RobotState], np.ndarray],
        gains: ProbeGains | None = None,
        name: str = "probe",
    ) -> None:
        super().__init__(inner)
        self.force, self.name = force, name
        self.gains = ProbeGains() if gains is None else gains
        self.earlier: dict[int, list[float]] = {}  # decision -> the fruit's earlier walls
        self.walls: dict[int, float] = {}  # decision -> this segment's wall (offset, m)
        self.touches: list[dict[str, float]] = []  # this segment's readings
        self.reset()

    # ------------------------------------------------------------- within a segment
    def reset(self) -> None:
        """Start a segment: the wrapped law's reset; the fruit's walls are kept."""
        self.inner.reset()
        self.walls = {}
        self.touches = []
        self._last: np.ndarray | None = None
        self._last_p = math.nan
        self._pending: tuple[int, np.ndarray, float, float] | None = None

    def floor(self, time_index: int) -> float:
        """The offset (m) along the normal below which this decision's offset is not taken."""
        if not self.gains.floor:
            return -math.inf
        g = self.gains
        floor = -math.inf
        for j in g.decisions:
            if time_index > j + g.hold:
                continue  # the wall found at j says nothing this far along the path
            if j in self.walls:
                floor = max(floor, self.walls[j] + g.margin)
            elif g.remember and time_index >= j - 1 and self.earlier.get(j):
                # in time to ramp in before the touch: the fruit's earlier walls there
                floor = max(floor, float(np.mean(self.earlier[j])) + g.margin)
        return floor

    def correct(
        self, time_index: int, phase: float, state: RobotState, nominal: np.ndarray
    ) -> tuple[np.ndarray, float]:
        """A touch, its reading, or the wrapped law's correction above the floor."""
        inner, g = self.inner, self.gains
        if self._pending is not None:
            j, d, f0, s0 = self._pending
            self._pending = None
            f = np.asarray(self.force(state), dtype=np.float64)
            rise = float(f @ d) - f0 if np.all(np.isfinite(f)) else math.nan
            distance = wall_distance(rise, g)
            touch = {"decision": j, "force_rise": rise, "distance": distance}
            self.touches.append(touch)
            inner.record_event(
                state.t, "probe", decision=j,
                force_rise=rise if math.isfinite(rise) else None,
                distance=distance if math.isfinite(distance) else None,
            )  # fmt: skip
            if math.isfinite(distance):
                self.walls[j] = s0 + distance
            if g.blind and self._last is not None:
                return self._floored(self._last, time_index, phase, state, nominal), self._last_p
        if time_index in g.decisions and self._last is not None:
            d = np.asarray(inner.direction(phase, state, nominal), dtype=np.float64)
            f = np.asarray(self.force(state), dtype=np.float64)
            if np.all(np.isfinite(f)) and np.all(np.isfinite(d)):
                self._pending = (time_index, d, float(f @ d), float(self._last @ d))
                return self._last - g.depth * d, self._last_p
        offset, p = inner.correct(time_index, phase, state, nominal)
        offset = self._floored(offset, time_index, phase, state, nominal, inner.tick_direction)
        self._last, self._last_p = offset, p
        return offset, p

    def _floored(
        self,
        offset: np.ndarray,
        time_index: int,
        phase: float,
        state: RobotState,
        nominal: np.ndarray,
        direction: tuple[float, float, float] | np.ndarray | None = None,
    ) -> np.ndarray:
        """``offset`` raised to this decision's floor along the law's direction."""
        inner = self.inner
        low = self.floor(time_index)
        if low == -math.inf:
            return offset
        # The decision's offset is reached a segment of the path later (paper mode).
        low = min(low, offset_limit(inner, float(phase) + 1.0 / 24.0))
        d = (
            np.asarray(direction)
            if direction is not None
            else inner.direction(phase, state, nominal)
        )
        s = float(offset @ d)
        if s < low and math.isfinite(s):
            offset = offset + (low - s) * d
        inner.clamp_state(low, math.inf)
        return offset

    def entry_offset(self, state: RobotState, start: np.ndarray) -> np.ndarray | None:
        """The wrapped law's entry offset."""
        return self.inner.entry_offset(state, start)

    # ------------------------------------------------------------- between segments
    def begin_fruit(self) -> None:
        """A new fruit: no walls."""
        self.earlier = {}

    def end_segment(self, outcome: str) -> None:
        """Keep this segment's walls for the fruit's next ones.

        The outcome does not matter: a wall is where the peel was, whatever became of the
        segment.
        """
        for j, wall in self.walls.items():
            self.earlier.setdefault(j, []).append(float(wall))

    def memory_state(self) -> dict[str, Any]:
        """The fruit's walls, by decision (JSON-safe)."""
        return {"walls": {str(j): list(v) for j, v in sorted(self.earlier.items())}}

    def load_memory(self, state: dict[str, Any]) -> None:
        """Take up :meth:`memory_state`'s state.

        Raises:
            InvalidValueError: If it is not ``{"walls": {decision: [offsets]}}``, naming what.
        """
        walls = state.get("walls") if isinstance(state, dict) else None
        if not isinstance(walls, dict):
            raise InvalidValueError(f"probe memory must be an object with walls; got {state!r:.80}")
        earlier: dict[int, list[float]] = {}
        for key, values in walls.items():
            try:
                j = int(key)
                vals = [float(v) for v in values]
            except (TypeError, ValueError) as exc:
                raise InvalidValueError(
                    f"probe memory walls must map decisions to lists of offsets; got "
                    f"{key!r}: {values!r:.60}"
                ) from exc
            if not all(math.isfinite(v) for v in vals):
                raise InvalidValueError(f"probe memory walls must be finite; got {vals!r:.60}")
            earlier[j] = vals
        self.earlier = earlier

    def to_dict(self) -> dict[str, Any]:
        """JSON-safe description: the wrapped law's and the probe's settings."""
        return {"name": self.name, "inner": self.inner.to_dict(), "probe": self.gains.to_dict()}
