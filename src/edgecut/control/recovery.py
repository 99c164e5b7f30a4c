"""Back the path off when the belief says the blade is caught: :class:`PathRecovery`."""

from __future__ import annotations

from typing import Any

import numpy as np

from edgecut._validation import check_in_range, check_positive
from edgecut.control.feedback import UncertaintyFeedback
from edgecut.control.wrapped import WrappedFeedback
from edgecut.exceptions import InvalidValueError
from edgecut.robot.base import RobotState

__all__ = ["PathRecovery"]


class PathRecovery(WrappedFeedback):
    """Back the path off when the belief says the blade is caught, then re-enter further in.

    The paper's remark on its failures: "the DMP can be reversed and re-applied with
    estimated corrections, as the classifier successfully reflected the event of knife being
    stuck in the peel". This wraps a controller (:class:`UncertaintyFeedback`): when its
    belief stays above ``trigger`` for ``trigger_time`` seconds, :attr:`path_rate` turns to -1
    and :func:`edgecut.trial.run_trial` runs the nominal path backwards for ``back_time``
    seconds (the poses it came along, in reverse), then forwards again with ``bias`` more
    offset away from the peel (along the schedule's direction, the total within the gain).
    After ``max_tries`` retreats it stops trying and the trial goes on as the physics
    decides; it never loops for ever (the trial loop also caps the time a retreat may add,
    and aborts a trial whose path has not reached its end when that time is used up).
    :meth:`correct` starts a retreat; :meth:`advance`, which the trial loop calls every
    tick, ends it, so a retreat lasts ``back_time`` in the paper's loop too, where
    :meth:`correct` runs once per segment.
    A collision-triggered roll-back with a growing margin is RoboNinja's (Xu et al., 2023).

    Args:
        inner: The controller whose correction and belief are used.
        trigger: Belief above which the blade is taken to be caught, in (0, 1).
        trigger_time: How long (s) the belief must stay above ``trigger``.
        back_time: How long (s) the path runs backwards per retreat.
        bias: Extra offset (m) away from the peel after each retreat.
        max_tries: Retreats per trial (>= 0).

    Raises:
        InvalidValueError: If a setting is out of range.
    """

    def __init__(
        self,
        inner: UncertaintyFeedback,
        *,
        trigger: float = 0.75,
        trigger_time: float = 0.1,
        back_time: float = 0.4,
        bias: float = 0.003,
        max_tries: int = 2,
    ) -> None:
        super().__init__(inner)
        self.trigger = check_in_range(trigger, "trigger", 1e-6, 1.0 - 1e-6)
        self.trigger_time = check_positive(trigger_time, "trigger_time", allow_zero=True)
        self.back_time = check_positive(back_time, "back_time")
        self.bias = check_positive(bias, "bias", allow_zero=True)
        if isinstance(max_tries, bool) or not isinstance(max_tries, int) or max_tries < 0:
            raise InvalidValueError(f"max_tries must be an int >= 0; got {max_tries!r}")
        self.max_tries = max_tries
        self.name = inner.name
        self.reset()

    def reset(self) -> None:
        """Start a new trial: forward, no retreats, no bias."""
        self.inner.reset()
        self.path_rate = 1.0
        self.tries = 0
        self._high = 0.0
        self._back_left = 0.0
        self._bias = 0.0
        self._last_t: float | None = None
        self._last_advance: float | None = None

    def advance(self, t: float) -> None:
        """Run the retreat's clock to time ``t`` (s).

        :func:`edgecut.trial.run_trial` calls it every tick, so a retreat ends after
        ``back_time`` whether or not :meth:`correct` runs in between (in the paper's loop it
        runs once per segment).
        """
        dt = 0.0 if self._last_advance is None else min(max(t - self._last_advance, 0.0), 0.1)
        self._last_advance = t
        if self.path_rate < 0.0:
            self._back_left -= dt
            if self._back_left <= 0.0:
                self.path_rate = 1.0
                self._bias = min(self._bias + self.bias, self.inner.schedule.gain)
                self.inner.record_event(t, "re_enter", bias=self._bias)

    def correct(
        self, time_index: int, phase: float, state: RobotState, nominal: np.ndarray
    ) -> tuple[np.ndarray, float]:
        """The inner correction plus the retreats' bias.

        May start a retreat (:attr:`path_rate` -1), which :meth:`advance` ends.
        """
        offset, p = self.inner.correct(time_index, phase, state, nominal)
        t = float(state.t)
        dt = 0.0 if self._last_t is None else min(max(t - self._last_t, 0.0), 0.1)
        self._last_t = t
        if self.path_rate > 0.0:
            self._high = self._high + dt if p > self.trigger else 0.0
            caught = p > self.trigger and self._high >= self.trigger_time
            if caught and self.tries < self.max_tries:
                self.tries += 1
                self.path_rate = -1.0
                self._back_left = self.back_time
                self._high = 0.0
                self.inner.record_event(t, "retreat", belief=p, attempt=self.tries)
        if self._bias > 0.0:
            d = self.inner.direction(float(phase), state, nominal)
            total = offset + self._bias * d
            gain = self.inner.schedule.gain
            norm = float(np.linalg.norm(total))
            offset = total if norm <= gain else total * (gain / norm)
        return offset, p

    def to_dict(self) -> dict[str, Any]:
        """JSON-safe description of the settings."""
        return {
            **self.inner.to_dict(),
            "recovery": {
                "trigger": self.trigger,
                "trigger_time": self.trigger_time,
                "back_time": self.back_time,
                "bias": self.bias,
                "max_tries": self.max_tries,
            },
        }
