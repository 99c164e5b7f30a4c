r"""An asymmetric proportional-integral law on the belief, with a cap at the path's end.

The paper's law maps the last snapshot's belief straight to the offset, :math:`s = 2 g
(p - p^*)`. One correction per segment is a sampled loop with one sample of delay, and
at a loop gain :math:`2 g\,\partial p / \partial s` above one it swings with period two
between the full gain away from the peel (a contact) and nearly the full gain toward it
(no contact), hitting the albedo every other segment (docs/control.md). On a fruit smaller
or larger than the demonstration's the boundary sits a steady few millimetres off the
nominal path, and a proportional law can hold a steady offset only at one exact belief.

:class:`PIGains` adds an integral term that learns the steady offset and lowers the
proportional gain that drives the swing. With :math:`e = p - p^*` and :math:`\Delta t`
the time since the last correction,

.. math::  s_I \leftarrow \operatorname{clip}\bigl(s_I + r(e)\,e\,\Delta t,\ -g,\ g\bigr),
           \qquad s = \operatorname{clip}\bigl(s_I + k(e)\,e,\ -c(\phi),\ c(\phi)\bigr)

with :math:`k(e), r(e)` the *back* gain and rate when :math:`e > 0` (the belief says peel:
move away from it) and the *approach* gain and rate otherwise, and :math:`c(\phi) = g`
except over the path's last part (phase :math:`\phi \ge` ``end_phase``), where it is
``end_cap``: the trial fails when the edge ends more than the goal tolerance from the
nominal goal, and a blade held the full gain away at the end, plus the arm's lag, ends
just past it (the failures of docs/control.md's "ending just past the goal tolerance").
Over the path's start (phase below ``entry_phase``) the blade stays at least ``entry_bias``
away from the peel, and takes that offset over the first segment, before the first
correction: the early failures of docs/control.md are edges the insertion left near the
hold depth, which went deeper before the first correction landed. The paper's law is the
special case ``back_gain = approach_gain = 2 g``, both rates 0,
``end_cap = g``. The integrator is a classic anti-windup PI: :math:`s_I` is clamped to
the gain, so a long contact cannot wind it past what the law may command (Åström and
Hägglund, Advanced PID Control, 2006, ch. 3).

Nothing here imports MuJoCo: :class:`~edgecut.control.UncertaintyFeedback` runs it.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

from edgecut._validation import check_in_range, check_positive

__all__ = ["PIGains"]


@dataclass(frozen=True)
class PIGains:
    """The gains of the asymmetric PI law (see the module docstring). SI units.

    Attributes:
        back_gain: Proportional offset (m) per unit belief error above the set point.
        approach_gain: Proportional offset (m) per unit belief error below it.
        back_rate: Integral rate (m/s) per unit belief error above the set point.
        approach_rate: Integral rate (m/s) per unit belief error below it.
        end_cap: Largest offset (m) once the path's phase reaches ``end_phase``; a value
            at or above the gain leaves the end uncapped.
        end_phase: Phase in [0, 1] from which ``end_cap`` holds.
        max_dt: Longest gap (s) between two corrections the integrator counts: a longer
            one (a held state, a paused arm) integrates as ``max_dt``.
        entry_bias: Offset (m) away from the peel the blade takes over the path's first
            segment, before the first correction (``UncertaintyFeedback.entry_offset``;
            the integrator starts there).
        entry_phase: Phase until which the law never brings the blade closer to the peel
            than ``entry_bias`` (``s``, ``s_i >= entry_bias``): the knife has just been
            inserted, and the insertion may have left the edge close to the hold depth.

    Raises:
        InvalidValueError: Naming the field, if a gain, rate or cap is negative or not
            finite, or ``end_phase`` is outside [0, 1].
    """

    back_gain: float
    approach_gain: float
    back_rate: float
    approach_rate: float
    end_cap: float = 0.0085
    end_phase: float = 0.9
    max_dt: float = 0.5
    entry_bias: float = 0.0
    entry_phase: float = 0.0

    def __post_init__(self) -> None:
        for name in ("back_gain", "approach_gain", "back_rate", "approach_rate"):
            object.__setattr__(
                self, name, check_positive(getattr(self, name), name, allow_zero=True)
            )
        object.__setattr__(self, "end_cap", check_positive(self.end_cap, "end_cap"))
        object.__setattr__(self, "end_phase", check_in_range(self.end_phase, "end_phase", 0, 1))
        object.__setattr__(self, "max_dt", check_positive(self.max_dt, "max_dt"))
        object.__setattr__(
            self, "entry_bias", check_positive(self.entry_bias, "entry_bias", allow_zero=True)
        )
        object.__setattr__(
            self, "entry_phase", check_in_range(self.entry_phase, "entry_phase", 0, 1)
        )

    def step(
        self, s_i: float, error: float, dt: float, phase: float, gain: float
    ) -> tuple[float, float]:
        """One correction: ``(s, s_i)``, the offset (m) along the direction and the integrator.

        Args:
            s_i: The integrator's state (m), within ``[-gain, gain]``.
            error: ``p - p*``, the belief's distance from the set point.
            dt: Seconds since the last correction (clamped to ``[0, max_dt]``).
            phase: Fraction of the nominal path done.
            gain: The schedule's gain ``g`` (m): ``|s| <= g`` and ``|s_i| <= g`` always.
        """
        up = error > 0.0
        dt = min(max(dt, 0.0), self.max_dt)
        rate = self.back_rate if up else self.approach_rate
        floor = min(self.entry_bias, gain) if phase < self.entry_phase else -gain
        s_i = min(max(s_i + rate * error * dt, floor), gain)
        k = self.back_gain if up else self.approach_gain
        limit = min(self.end_cap, gain) if phase >= self.end_phase else gain
        s = min(max(s_i + k * error, max(floor, -limit)), limit)
        return s, s_i

    def to_dict(self) -> dict[str, Any]:
        """JSON-safe fields."""
        return asdict(self)
