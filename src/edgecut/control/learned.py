"""A learned policy as a controller: :class:`PolicyController`.

At each decision it assembles the observation ``edgecut/Scoop-v0`` gives its agent
(:func:`edgecut.control.observation.observe`: the efforts, time index, phase, the offset in
force, the schedule's direction, the estimated contact force along it and the classifier's
belief), asks its :class:`~edgecut.control.policy.LinearPolicy` for the action ``u`` in
[-1, 1] and corrects by ``g u d(t)``, as the environment's
:class:`~edgecut.gym.correction.ActionCorrection` does. The trial loop and every campaign
run it like any controller (``reset``, ``correct``; ``events`` and ``abort_reason``).

A tick whose efforts, force estimate, belief or action is not finite holds the last
correction (a ``held_correction`` event); ``max_bad_ticks`` of them in a row ask the trial
to abort. No NaN reaches a command. Nothing here imports the simulator.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
import numpy.typing as npt

from edgecut.control.feedback import BeliefModel, check_parts
from edgecut.control.observation import observation_bounds, observe
from edgecut.control.policy import LinearPolicy
from edgecut.control.schedules import GainSchedule
from edgecut.exceptions import InvalidValueError
from edgecut.robot.base import RobotState

__all__ = ["PolicyController"]


class PolicyController:
    """A :class:`~edgecut.control.policy.LinearPolicy` correcting the path (module docstring).

    Args:
        policy: The policy.
        classifier: Anything with ``proba_one(effort, time_index)``: the observation's
            ``belief`` (and the belief recorded).
        schedule: The gain schedule: its gain ``g`` bounds the offset, its direction is the
            action's (the policy's ``direction``, built by the registry).
        force_estimate: ``f(state) -> (3,)`` external force (N) on the tool, for the
            observation's ``contact``.
        effort_limit: The arm's seven effort limits (N·m), the observation's bounds.
        name: Name recorded in trial records.
        max_bad_ticks: Unusable ticks in a row after which the trial is aborted (>= 1).

    Raises:
        InvalidValueError: If the classifier has no ``proba_one``, the schedule is not a
            :class:`~edgecut.control.GainSchedule`, or ``max_bad_ticks`` is not an int >= 1.
    """

    def __init__(
        self,
        policy: LinearPolicy,
        classifier: BeliefModel,
        schedule: GainSchedule,
        force_estimate: Callable[[RobotState], np.ndarray],
        effort_limit: npt.ArrayLike,
        name: str = "learned",
        max_bad_ticks: int = 5,
    ) -> None:
        if not isinstance(policy, LinearPolicy):
            raise InvalidValueError(f"policy must be a LinearPolicy; got {type(policy).__name__}")
        check_parts(classifier, schedule)
        if (
            isinstance(max_bad_ticks, bool)
            or not isinstance(max_bad_ticks, int)
            or max_bad_ticks < 1
        ):
            raise InvalidValueError(f"max_bad_ticks must be an int >= 1; got {max_bad_ticks!r}")
        self.policy = policy
        self.classifier = classifier
        self.schedule = schedule
        self.force_estimate = force_estimate
        self._low, self._high = observation_bounds(effort_limit)
        self.name = name
        self.max_bad_ticks = max_bad_ticks
        self.reset()

    def reset(self) -> None:
        """Start a new trial: no correction, no events."""
        self.offset = np.zeros(3)
        self._belief = math.nan
        self._bad_run = 0
        self.bad_ticks = 0
        self.events: list[dict[str, Any]] = []
        self.abort_reason: str | None = None

    def direction(self, phase: float, state: RobotState, nominal: np.ndarray) -> np.ndarray:
        """The schedule's unit direction (3,) at this tick."""
        rot = state.tool_pose.matrix if self.schedule.frame == "tool" else None
        return self.schedule.direction(phase, rot, nominal if self.schedule.needs_pose else None)

    def observation(
        self, time_index: int, phase: float, state: RobotState, nominal: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, float]:
        """The observation (17,) at this decision, the direction (3,) and the belief."""
        d = self.direction(phase, state, nominal)
        force = self.force_estimate(state)
        contact = float(force @ d)
        belief = float(self.classifier.proba_one(state.effort, time_index))
        obs = observe(
            state.effort,
            time_index,
            phase,
            self.offset,
            self.schedule.gain,
            d,
            contact,
            belief,
            self._low,
            self._high,
        )
        return obs, d, belief

    def _hold(self, state: RobotState, why: str) -> tuple[np.ndarray, float]:
        self.bad_ticks += 1
        self._bad_run += 1
        self.events.append({"t": float(state.t), "what": "held_correction", "reason": why})
        if self._bad_run >= self.max_bad_ticks and self.abort_reason is None:
            self.abort_reason = (
                f"{self._bad_run} ticks in a row without a usable action (last: {why}); "
                f"max_bad_ticks={self.max_bad_ticks}"
            )
            self.events.append({"t": float(state.t), "what": "abort", "reason": self.abort_reason})
        return self.offset.copy(), self._belief

    def correct(
        self, time_index: int, phase: float, state: RobotState, nominal: np.ndarray
    ) -> tuple[np.ndarray, float]:
        """The offset (3,) (m), ``g u d(t)``, and the classifier's belief at this decision."""
        effort = np.asarray(state.effort, dtype=np.float64)
        if effort.shape != self._low[:7].shape or not np.all(np.isfinite(effort)):
            return self._hold(state, f"unusable efforts {effort.tolist()}")
        try:
            obs, d, belief = self.observation(time_index, float(phase), state, nominal)
        except InvalidValueError as exc:
            return self._hold(state, f"classifier refused the input: {exc}")
        if not math.isfinite(belief) or not np.all(np.isfinite(obs)):
            return self._hold(state, "non-finite observation")
        u = self.policy(obs)
        if not math.isfinite(u):
            return self._hold(state, "non-finite action")
        self._bad_run = 0
        offset = (self.schedule.gain * u) * d
        if not np.all(np.isfinite(offset)):
            return self._hold(state, "non-finite offset")
        self.offset = np.asarray(offset, dtype=np.float64)
        self._belief = belief
        return self.offset.copy(), belief
