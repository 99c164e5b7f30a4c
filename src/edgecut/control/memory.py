r"""The controller with memory: ``robust`` kept inside the corridor the fruit's good cuts found.

A person scooping a grapefruit does not cut its fourth segment as if it were the first.
:class:`FruitMemory` wraps the ``robust`` controller (:data:`~edgecut.control.registry.ROBUST`,
which runs within each segment as it is) and keeps, from segment to segment of one fruit, a
:class:`~edgecut.control.boundary_belief.BoundaryBelief` about the fruit's **good path**:
the offset :math:`g(\phi)` along the boundary normal (positive toward the fruit's centre) at
which a segment of this fruit was cut successfully, as a profile of a few coefficients.

Why that and not the boundary itself: the arm never senses the boundary, only where the law
held the blade and how the segment ended. On ``robust``'s trials of the wall world
world-01 (30 fruits, 4 segments each; docs/control.md, "The controller with memory") its
segments failed in two ways the fruit predicts: **torn** segments are ones the law backed 5-8
mm off toward the centre on a false peel belief, on fruits whose good segments it had cut
near the nominal path; **stuck** ones went closer to the peel than the fruit's good segments
had. Between segments (never during one: the per-tick cost is ``robust``'s plus a clamp):

* **measure**: a successful segment's offsets, at the corrections past ``from_phase`` (the
  law's output as commanded, read from the controller's own corrections, never from the
  simulator), are fitted with :func:`~edgecut.control.boundary_belief.fit_profile` and
  folded into the belief (failed segments are not a good path and are not folded in);
* **the outcome** a person reports moves a shift: ``stuck_in_peel`` adds ``stuck_step``
  (toward the centre), ``segment_torn`` takes off ``torn_step``, within ``±max_shift``;
* **plan** the next segment: the corridor :math:`\hat g(\phi) + m \pm (w + z\,\sigma)`, the
  belief's mean profile plus the shift, ``width`` :math:`w` plus ``caution`` :math:`z` times
  the posterior standard deviation of the mean; the wrapped law's offset along the normal,
  and its integrator (:meth:`~edgecut.control.UncertaintyFeedback.clamp_state`), are kept
  inside it. Before the fruit's first good segment there is no corridor, and the
  controller is ``robust`` to the bit (``tests/test_memory.py``).

Its state (the belief's sums, the shift) is :meth:`FruitMemory.memory_state`, stored with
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
from edgecut.control.touch_map import TouchMap
from edgecut.control.wrapped import WrappedFeedback
from edgecut.exceptions import InvalidValueError
from edgecut.robot.base import RobotState

__all__ = ["OUTCOMES", "FruitMemory", "MemoryGains"]

OUTCOMES = ("success", "stuck_in_peel", "segment_torn", "aborted", "unknown")
"""The outcomes ``end_segment`` takes (``"unknown"``: nobody said)."""


@dataclass(frozen=True)
class MemoryGains:
    """The memory's settings (SI units). See the module docstring.

    Attributes:
        n_coef: Coefficients of the good path's profile (1: an offset; 2: and a tilt).
        prior_std: Prior standard deviation (m) of each of the fruit's coefficients.
        segment_std: Standard deviation (m) of one good segment's profile about its
            fruit's.
        width: Half-width (m) of the corridor about the good path.
        caution: ``z``: the corridor widens by ``z`` posterior standard deviations.
        stuck_step: Shift (m) toward the centre after a segment reported stuck in the peel.
        torn_step: Shift (m) away from the centre after a segment reported torn.
        max_shift: Largest shift (m) either way.
        corridor: Keep the law inside the corridor at all; ``False`` leaves only the
            outcome's gain changes below.
        setpoint_step: After each segment reported stuck, the law's set point is lowered
            by this much for the rest of the fruit (it backs off sooner), raised after each
            torn one; 0 leaves it.
        contact_step: Likewise the contact gain, scaled by ``1 + level * contact_step``.
        max_level: Largest number of such steps either way.
        ceiling: Bound the corridor toward the centre too; ``False`` keeps only its floor
            (the law may back off from the peel as far as it likes, never come closer to
            it than the fruit's good path less the half-width).
        from_phase: Corrections before this phase are left out of the measurement (the
            entry, where the law's floor and not the fruit sets the offset).
        touch: Keep the law above the fruit's :class:`~edgecut.control.touch_map.TouchMap`
            too: the envelope of every earlier segment's offsets, looking ahead.
        touch_lead: The map's look-ahead (phase).
        touch_scale: The fraction of the envelope kept as the floor.
        touch_cap: The map's largest floor (m).
        stuck_push: After a segment reported stuck, the floor over the ``touch_lead``
            before where it stuck rises to its largest offset there plus this (m).
        touch_from: The segments the map learns from: ``"all"`` or ``"stuck"`` (only those
            reported stuck in the peel; until one is, the controller is ``robust``).
    """

    n_coef: int = 2
    prior_std: float = 0.004
    segment_std: float = 0.0015
    width: float = 0.0
    caution: float = 0.0
    stuck_step: float = 0.001
    torn_step: float = 0.001
    max_shift: float = 0.003
    corridor: bool = True
    setpoint_step: float = 0.0
    contact_step: float = 0.0
    max_level: int = 2
    ceiling: bool = False
    from_phase: float = 0.15
    touch: bool = False
    touch_lead: float = 0.1
    touch_scale: float = 0.8
    touch_cap: float = 0.008
    stuck_push: float = 0.0
    touch_from: str = "all"

    def __post_init__(self) -> None:
        if isinstance(self.n_coef, bool) or not isinstance(self.n_coef, int):
            raise InvalidValueError(f"n_coef must be an int in 1..4; got {self.n_coef!r}")
        check_in_range(self.n_coef, "n_coef", 1, 4)
        for name in ("prior_std", "segment_std"):
            object.__setattr__(self, name, check_positive(getattr(self, name), name))
        for name in ("ceiling", "corridor", "touch"):
            if not isinstance(getattr(self, name), bool):
                raise InvalidValueError(
                    f"{name} must be true or false; got {getattr(self, name)!r}"
                )
        if isinstance(self.max_level, bool) or not isinstance(self.max_level, int):
            raise InvalidValueError(f"max_level must be an int >= 0; got {self.max_level!r}")
        check_in_range(self.max_level, "max_level", 0, 10)
        for name in (
            "width", "caution", "stuck_step", "torn_step", "max_shift", "setpoint_step",
            "contact_step", "touch_cap", "stuck_push",
        ):  # fmt: skip
            value = check_positive(getattr(self, name), name, allow_zero=True)
            object.__setattr__(self, name, value)
        object.__setattr__(self, "from_phase", check_in_range(self.from_phase, "from_phase", 0, 1))
        if self.touch_from not in ("all", "stuck"):
            raise InvalidValueError(f"touch_from must be 'all' or 'stuck'; got {self.touch_from!r}")
        for name in ("touch_lead", "touch_scale"):
            object.__setattr__(self, name, check_in_range(getattr(self, name), name, 0, 1))

    def to_dict(self) -> dict[str, Any]:
        """JSON-safe fields."""
        return asdict(self)


def _profile(coefs: tuple[float, ...], phase: float) -> float:
    """``sum_j coefs[j] P_j(2 phase - 1)`` in scalar arithmetic (``basis``'s, to rounding).

    The per-tick path: Legendre's three-term recurrence on floats, where
    :func:`~edgecut.control.boundary_belief.basis` builds arrays.
    """
    x = 2.0 * phase - 1.0
    p_prev, p = 1.0, x
    total = coefs[0]
    for j in range(1, len(coefs)):
        if j > 1:
            p_prev, p = p, ((2 * j - 1) * x * p - (j - 1) * p_prev) / j
        total += coefs[j] * p
    return total


class FruitMemory(WrappedFeedback):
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
        super().__init__(inner)
        self.gains = MemoryGains() if gains is None else gains
        self.name = name
        g = self.gains
        self.belief = BoundaryBelief([g.prior_std] * g.n_coef, [g.segment_std] * g.n_coef)
        self.shift = 0.0
        self.level = 0  # stuck segments less torn ones, within ±max_level
        self._setpoint, self._contact_gain = inner.setpoint, inner.contact_gain
        self._centre: np.ndarray | None = None  # the corridor's centre profile, if any
        self._coefs: tuple[float, ...] = ()
        self._half = math.inf
        self._trace: list[tuple[float, Any]] = []  # (phase, s) or (phase, (offset, d))
        self.touch = (
            TouchMap(lead=g.touch_lead, scale=g.touch_scale, cap=g.touch_cap) if g.touch else None
        )
        self.reset()

    # ------------------------------------------------------------- within a segment
    def reset(self) -> None:
        """Start a segment: the wrapped law's reset, at the fruit's gains; the memory is kept."""
        g = self.gains
        self.inner.setpoint = min(max(self._setpoint - self.level * g.setpoint_step, 0.05), 0.95)
        self.inner.contact_gain = self._contact_gain * max(1.0 + self.level * g.contact_step, 0.0)
        self.inner.reset()
        self._trace = []

    def corridor(self, phase: float) -> tuple[float, float]:
        """``(low, high)``: the offsets (m) along the normal this segment may take at ``phase``.

        ``(-inf, inf)`` before the fruit's first good segment.
        """
        if self._centre is None or not self.gains.corridor:
            return -math.inf, math.inf
        c = _profile(self._coefs, phase) + self.shift
        return c - self._half, c + self._half if self.gains.ceiling else math.inf

    def correct(
        self, time_index: int, phase: float, state: RobotState, nominal: np.ndarray
    ) -> tuple[np.ndarray, float]:
        """The wrapped law's correction, kept inside the corridor and above the touch map.

        The offset along the normal is taken with the wrapped law's own direction of this
        tick (:attr:`~edgecut.control.UncertaintyFeedback.tick_direction`), worked out
        again only on a tick the law took by its Python path without one. Where neither
        the corridor nor the map bounds this tick, what the measurement needs is kept and
        the projection is done between segments: the tick is the wrapped law's.
        """
        inner = self.inner
        offset, p = inner.correct(time_index, phase, state, nominal)
        phase = float(phase)
        low, high = (-math.inf, math.inf) if self._centre is None else self.corridor(phase)
        touch = self.touch
        if touch is not None:
            floor = touch.at(phase)
            if floor > low:
                low = floor
        if low != -math.inf or high != math.inf:
            d = inner.tick_direction
            dx, dy, dz = inner.direction(phase, state, nominal).tolist() if d is None else d
            ox, oy, oz = offset.tolist()
            s = ox * dx + oy * dy + oz * dz
            clamped = min(max(s, low), high)
            if clamped != s and math.isfinite(clamped):
                k = clamped - s
                offset = np.array((ox + k * dx, oy + k * dy, oz + k * dz))
                s = clamped
            inner.clamp_state(low, high)
            if phase >= self.gains.from_phase and math.isfinite(s):
                self._trace.append((phase, s))
        elif phase >= self.gains.from_phase:
            d = inner.tick_direction
            if d is None:
                d = tuple(inner.direction(phase, state, nominal).tolist())
            self._trace.append((phase, (offset, d)))
        return offset, p

    def _offsets(self) -> np.ndarray:
        """(2, m): the segment's phases and offsets along the normal, in tick order.

        The ticks :meth:`correct` left unprojected are projected here with the arithmetic
        it would have used (the same numbers, to the bit).
        """
        rows = []
        for phase, item in self._trace:
            if not isinstance(item, float):
                (ox, oy, oz), (dx, dy, dz) = item[0].tolist(), item[1]
                item = ox * dx + oy * dy + oz * dz
                if not math.isfinite(item):
                    continue
            rows.append((phase, item))
        return np.array(rows, dtype=np.float64).reshape(-1, 2).T

    def entry_offset(self, state: RobotState, start: np.ndarray) -> np.ndarray | None:
        """The wrapped law's entry offset, kept inside the corridor at the path's start."""
        entry = self.inner.entry_offset(state, start)
        if self._centre is None or not self.gains.corridor:
            return entry
        d = self.inner.direction(0.0, state, np.asarray(start, dtype=np.float64))
        base = np.zeros(3) if entry is None else entry
        s = float(base @ d)
        low, high = self.corridor(0.0)
        clamped = min(max(s, low), high)
        self.inner.clamp_state(low, high)
        return base + (clamped - s) * d

    # ------------------------------------------------------------- between segments
    def begin_fruit(self) -> None:
        """A new fruit: the prior, no shift, no corridor."""
        self.belief.reset()
        if self.touch is not None:
            self.touch.reset()
        self.shift = 0.0
        self.level = 0
        self._replan()

    def end_segment(self, outcome: str) -> None:
        """Fold the segment's corrections (if it succeeded) and its outcome in; replan.

        Raises:
            InvalidValueError: If ``outcome`` is not one of :data:`OUTCOMES`.
        """
        if outcome not in OUTCOMES:
            raise InvalidValueError(
                f"outcome must be one of {', '.join(OUTCOMES)}; got {outcome!r}"
            )
        g = self.gains
        phase, s = self._offsets()
        if outcome == "success" and len(phase):
            measured = fit_profile(phase, s, g.n_coef)
            if measured is not None:
                self.belief.add(measured)
        learn = g.touch_from == "all" or outcome == "stuck_in_peel"
        if self.touch is not None and len(phase) and learn:
            self.touch.add(phase, s)
            if outcome == "stuck_in_peel" and g.stuck_push > 0.0:
                self.touch.push(float(phase[-1]), g.stuck_push)
        if outcome == "stuck_in_peel":
            self.shift = min(self.shift + g.stuck_step, g.max_shift)
            self.level = min(self.level + 1, g.max_level)
        elif outcome == "segment_torn":
            self.shift = max(self.shift - g.torn_step, -g.max_shift)
            self.level = max(self.level - 1, -g.max_level)
        self._replan()

    def _replan(self) -> None:
        if self.belief.n_segments == 0:
            self._centre, self._half = None, math.inf
            return
        mean, cov = self.belief.posterior()
        b = basis(np.linspace(0.0, 1.0, 11), self.gains.n_coef)
        sd = float(np.sqrt(np.maximum(np.einsum("ij,jk,ik->i", b, cov, b), 0.0)).mean())
        self._centre = mean
        self._coefs = tuple(float(v) for v in mean)
        self._half = self.gains.width + self.gains.caution * sd

    def memory_state(self) -> dict[str, Any]:
        """The belief's sums and the shift (JSON-safe)."""
        state = {
            "belief": self.belief.to_dict(),
            "shift": float(self.shift),
            "level": int(self.level),
        }
        if self.touch is not None:
            state["touch"] = self.touch.to_dict()
        return state

    def load_memory(self, state: dict[str, Any]) -> None:
        """Take up :meth:`memory_state`'s state and plan the segment from it.

        Raises:
            InvalidValueError: If a key is missing or of the wrong kind, naming it.
        """
        if not isinstance(state, dict) or "belief" not in state or "shift" not in state:
            raise InvalidValueError(
                f"memory must be an object with belief and shift; got {state!r:.80}"
            )
        shift = state["shift"]
        if isinstance(shift, bool) or not isinstance(shift, (int, float)):
            raise InvalidValueError(f"memory shift must be a number; got {shift!r}")
        cap = self.gains.max_shift
        level = state.get("level", 0)
        if isinstance(level, bool) or not isinstance(level, int):
            raise InvalidValueError(f"memory level must be an int; got {level!r}")
        if self.touch is not None:
            if "touch" not in state:
                raise InvalidValueError(f"memory must have touch (its map); got {state!r:.80}")
            self.touch.load(state["touch"])
        self.belief.load(state["belief"])
        self.shift = check_in_range(float(shift), "memory shift", -cap, cap)
        self.level = int(
            check_in_range(level, "memory level", -self.gains.max_level, self.gains.max_level)
        )
        self._replan()

    def to_dict(self) -> dict[str, Any]:
        """JSON-safe description: the wrapped law's and the memory's settings."""
        return {"name": self.name, "inner": self.inner.to_dict(), "memory": self.gains.to_dict()}
