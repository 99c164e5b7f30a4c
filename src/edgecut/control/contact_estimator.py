r"""A RoboNinja-style peer: estimate the boundary from contact events, follow it with a tolerance.

Written from the description of RoboNinja (Xu, Xian, Lin, Chi, Huang, Gan and Song,
"RoboNinja: Learning an Adaptive Cutting Policy for Multi-Material Objects", RSS 2023): an
interactive state estimator turns *sparse collision information* into an estimate of the
hidden core's position and geometry, and the cutting policy follows that estimate at a
*tolerance*, a safety distance that grows with every collision ("the tolerance value
modulates the policy's conservativeness when encountering collisions"). RoboNinja learns
its policy in a differentiable simulator and senses collisions with a force sensor; here
the policy is the estimate plus the tolerance, written out, and the force comes from the
arm's efforts (:func:`~edgecut.control.force.jacobian_force_estimate`), the observation the
other controllers have. It does not use the medium classifier.

Per tick (continuous mode), with :math:`d(\phi)` the boundary normal
(:class:`~edgecut.control.schedules.RadialSchedule`, positive toward the fruit's centre) and
:math:`s` the blade's commanded offset along it:

* **contact**: the estimated force along :math:`d` above ``contact_force`` for
  ``contact_ticks`` ticks in a row (the peel pushes the blade back toward the centre; on
  ``robust``'s trials of world-01 this force is 0.7 N at the median tick in the pulp, 6.2 N
  at its 95th percentile, 3.3 N at the median tick in the peel: the default threshold is
  the pulp's 95th percentile). A contact's onset records the point :math:`(\phi, s)`, a
  point on the boundary;
* **estimate**: the boundary's profile :math:`b(\phi) = \sum_j w_j P_j(2\phi - 1)` (the
  basis of :mod:`~edgecut.control.boundary_belief`), the Bayesian least-squares fit to every
  contact point of the fruit so far (the points of earlier segments with the segments'
  spread added to their noise), on a zero-mean Gaussian prior;
* **tolerance**: :math:`\tau` starts each segment at ``tolerance`` (0: on the estimate)
  and grows by ``tolerance_step`` at each contact's onset, up to ``max_tolerance`` (3 mm;
  with 2 mm to start and 5 mm at most it tore 50 of world-01's 120 segments: the nominal
  path already runs a few millimetres inside the pulp there, and the fruit's left margin
  is 8 mm);
* **plan**: :math:`s = \hat b(\phi) + \tau`, clamped to the gain; the offset moves toward it
  at most ``max_speed``.

The contact points are its memory across a fruit's segments
(:class:`edgecut.trial.Remembering`): RoboNinja's estimate too is built up cut after cut.
A non-finite effort or force holds the last offset; ``max_bad_ticks`` of them in a row
abort the trial. No NaN reaches a command.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from edgecut._validation import check_positive
from edgecut.control.boundary_belief import basis
from edgecut.control.schedules import GainSchedule
from edgecut.exceptions import InvalidValueError
from edgecut.robot.base import RobotState

__all__ = ["ContactEstimator", "EstimatorGains"]


@dataclass(frozen=True)
class EstimatorGains:
    """The estimator's settings (SI units). See the module docstring.

    Attributes:
        contact_force: Force (N) along the boundary normal above which the blade is in
            contact.
        tolerance: The tolerance (m) each segment starts at.
        tolerance_step: Tolerance (m) added at each contact's onset.
        n_coef: Coefficients of the boundary profile.
        prior_std: Prior standard deviation (m) of each coefficient.
        point_std: Noise (m) of one contact point.
        segment_std: Spread (m) of a segment's boundary about its fruit's, added to the
            noise of earlier segments' points.
        max_speed: Fastest the offset moves (m/s).
        contact_ticks: Consecutive ticks above ``contact_force`` that make a contact (the
            force estimate is noisy: one tick above it is not a collision).
        max_tolerance: Largest tolerance (m): a blade held further from the boundary
            than the fruit's left margin leaves the segment on the membrane.
    """

    contact_force: float = 6.0
    tolerance: float = 0.0
    tolerance_step: float = 0.0005
    n_coef: int = 2
    prior_std: float = 0.004
    point_std: float = 0.001
    segment_std: float = 0.002
    max_speed: float = 0.02
    contact_ticks: int = 3
    max_tolerance: float = 0.003

    def __post_init__(self) -> None:
        if isinstance(self.n_coef, bool) or not isinstance(self.n_coef, int):
            raise InvalidValueError(f"n_coef must be an int in 1..4; got {self.n_coef!r}")
        if not 1 <= self.n_coef <= 4:
            raise InvalidValueError(f"n_coef must be an int in 1..4; got {self.n_coef!r}")
        if isinstance(self.contact_ticks, bool) or not isinstance(self.contact_ticks, int):
            raise InvalidValueError(
                f"contact_ticks must be an int >= 1; got {self.contact_ticks!r}"
            )
        if self.contact_ticks < 1:
            raise InvalidValueError(
                f"contact_ticks must be an int >= 1; got {self.contact_ticks!r}"
            )
        for name in (
            "contact_force", "prior_std", "point_std", "segment_std", "max_speed",
            "max_tolerance",
        ):  # fmt: skip
            object.__setattr__(self, name, check_positive(getattr(self, name), name))
        for name in ("tolerance", "tolerance_step"):
            value = check_positive(getattr(self, name), name, allow_zero=True)
            object.__setattr__(self, name, value)

    def to_dict(self) -> dict[str, Any]:
        """JSON-safe fields."""
        return asdict(self)


class ContactEstimator:
    """The RoboNinja-style controller (the module docstring).

    Args:
        schedule: The direction and gain (a radial schedule: the boundary normal).
        force_estimate: ``f(state) -> (3,)`` force (N) on the tool, from the efforts.
        gains: The estimator's settings.
        name: Name recorded in trial records.
        max_bad_ticks: Consecutive unusable ticks after which the trial is aborted.

    Raises:
        InvalidValueError: If ``schedule`` is not a gain schedule or ``force_estimate`` is
            not callable.
    """

    def __init__(
        self,
        schedule: GainSchedule,
        force_estimate: Callable[[RobotState], np.ndarray],
        gains: EstimatorGains | None = None,
        name: str = "roboninja",
        max_bad_ticks: int = 5,
    ) -> None:
        if not isinstance(schedule, GainSchedule):
            raise InvalidValueError(
                f"schedule must be a GainSchedule; got {type(schedule).__name__}"
            )
        if not callable(force_estimate):
            raise InvalidValueError(
                f"force_estimate must be callable; got {type(force_estimate).__name__}"
            )
        self.schedule = schedule
        self.force_estimate = force_estimate
        self.gains = EstimatorGains() if gains is None else gains
        self.name = name
        self.max_bad_ticks = int(max_bad_ticks)
        self._old: list[tuple[float, float]] = []  # earlier segments' contact points
        self._offset = np.zeros(3)
        self.begin_fruit()
        self.reset()

    # ------------------------------------------------------------- the estimate
    def _fit(self) -> np.ndarray:
        g = self.gains
        points = [(p, s, g.point_std**2 + g.segment_std**2) for p, s in self._old]
        points += [(p, s, g.point_std**2) for p, s in self._new]
        n = g.n_coef
        if not points:
            return np.zeros(n)
        phase, s, var = (np.array(v) for v in zip(*points, strict=True))
        b = basis(phase, n)
        w = 1.0 / var
        a = (b * w[:, None]).T @ b + np.eye(n) / g.prior_std**2
        return np.asarray(np.linalg.solve(a, (b * w[:, None]).T @ s), dtype=np.float64)

    def estimate(self, phase: float) -> float:
        """The boundary's estimated offset (m) along the normal at ``phase``."""
        return float(basis(phase, self.gains.n_coef)[0] @ self._w)

    def _plan(self, phase: float) -> float:
        gain = self.schedule.gain
        return min(max(self.estimate(phase) + self.tolerance, -gain), gain)

    # ------------------------------------------------------------- within a segment
    def reset(self) -> None:
        """Start a segment: the tolerance back to its start; the fruit's points kept.

        Only ``end_segment`` adds a segment's points to the fruit's: trials run without the
        memory calls (one segment per fruit) each start from the prior.
        """
        self._new: list[tuple[float, float]] = []
        self._w = self._fit()
        self.tolerance = self.gains.tolerance
        self._s = self._plan(0.0)
        self._in_contact = False
        self._above = 0
        self._last_t: float | None = None
        self._bad_run = 0
        self.events: list[dict[str, Any]] = []
        self.abort_reason: str | None = None
        self._offset = np.zeros(3)

    def _bad(self, state: RobotState, why: str) -> tuple[np.ndarray, float]:
        self._bad_run += 1
        self.events.append({"t": float(state.t), "what": "bad_tick", "why": why})
        if self._bad_run >= self.max_bad_ticks and self.abort_reason is None:
            self.abort_reason = f"{self._bad_run} unusable ticks in a row ({why})"
        return self._offset.copy(), 0.5

    def _direction(self, phase: float, state: RobotState, nominal: np.ndarray) -> np.ndarray:
        rot = state.tool_pose.matrix if self.schedule.frame == "tool" else None
        return self.schedule.direction(phase, rot, nominal if self.schedule.needs_pose else None)

    def entry_offset(self, state: RobotState, start: np.ndarray) -> np.ndarray | None:
        """The plan's offset at the path's start."""
        d = self._direction(0.0, state, np.asarray(start, dtype=np.float64))
        self._offset = self._s * d
        return self._offset.copy()

    def correct(
        self, time_index: int, phase: float, state: RobotState, nominal: np.ndarray
    ) -> tuple[np.ndarray, float]:
        """This tick's offset and the contact indicator (1 in contact, 0 not)."""
        effort = np.asarray(state.effort, dtype=np.float64)
        if not np.all(np.isfinite(effort)):
            return self._bad(state, "non-finite effort")
        force = np.asarray(self.force_estimate(state), dtype=np.float64)
        if force.shape != (3,) or not np.all(np.isfinite(force)):
            return self._bad(state, "unusable force estimate")
        self._bad_run = 0
        phase = float(phase)
        d = self._direction(phase, state, np.asarray(nominal, dtype=np.float64))
        self._above = self._above + 1 if float(force @ d) > self.gains.contact_force else 0
        contact = self._above >= self.gains.contact_ticks
        if contact and not self._in_contact:
            self._new.append((phase, self._s))
            self._w = self._fit()
            cap = min(self.gains.max_tolerance, self.schedule.gain)
            self.tolerance = min(self.tolerance + self.gains.tolerance_step, cap)
            self.events.append(
                {"t": float(state.t), "what": "contact", "phase": phase, "offset": self._s}
            )
        self._in_contact = contact
        t = float(state.t)
        dt = 0.0 if self._last_t is None else min(max(t - self._last_t, 0.0), 0.1)
        self._last_t = t
        target = self._plan(phase)
        step = self.gains.max_speed * dt
        self._s = min(max(target, self._s - step), self._s + step)
        offset = self._s * d
        if not np.all(np.isfinite(offset)):  # pragma: no cover - a guard
            return self._bad(state, "non-finite offset")
        self._offset = offset
        return offset.copy(), 1.0 if contact else 0.0

    # ------------------------------------------------------------- between segments
    def begin_fruit(self) -> None:
        """A new fruit: no contact points."""
        self._old = []
        self._new = []

    def end_segment(self, outcome: str) -> None:
        """The segment's contact points join the fruit's (the outcome is not used)."""
        self._old.extend(self._new)
        self._new = []

    def memory_state(self) -> dict[str, Any]:
        """The fruit's contact points (JSON-safe)."""
        return {"points": [[p, s] for p, s in self._old + self._new]}

    def load_memory(self, state: dict[str, Any]) -> None:
        """Take up :meth:`memory_state`'s points.

        Raises:
            InvalidValueError: If ``points`` is missing or not a list of finite pairs.
        """
        pts = state.get("points") if isinstance(state, dict) else None
        if not isinstance(pts, list) or not all(
            isinstance(p, list)
            and len(p) == 2
            and all(isinstance(v, (int, float)) and math.isfinite(v) for v in p)
            for p in pts
        ):
            raise InvalidValueError(
                f"memory must be an object with points, a list of [phase, offset] pairs; got "
                f"{state!r:.80}"
            )
        self._old = [(float(p), float(s)) for p, s in pts]
        self._new = []

    def to_dict(self) -> dict[str, Any]:
        """JSON-safe description of the settings."""
        return {"name": self.name, "schedule": self.schedule.to_dict(), **self.gains.to_dict()}
