r"""The uncertainty-driven correction of the paper, its gain schedules and its safety limits.

Per control tick (or per segment, in the paper's protocol) the controller turns the joint
efforts and the time index into the belief :math:`p = \Pr(\text{peel} \mid \tau_t, t)` and
corrects the nominal DMP position (equations (4)-(5) of the paper):

.. math::  y'_t = y_t + \Delta_t, \qquad \Delta_t = K_t\,(p - 0.5), \qquad
           K_t = 2\,g\,d(t)

with :math:`d(t)` the unit direction of the gain schedule and :math:`g` its gain (m), so
that :math:`p = 1` moves the knife exactly :math:`g` along :math:`d` ("100 % probability
of peel would translate the movement 10 mm away from the nominal trajectory") and
:math:`p = 0.5`, where the classifier is least sure and the blade is on the boundary,
leaves the nominal path untouched.

The paper's law is *proportional*: the offset follows the belief of the last snapshot.
:class:`UncertaintyFeedback` also has an *integral* law (``law="integral"``), a boundary
servo: the offset's coordinate :math:`s` along :math:`d(t)` moves at a speed proportional
to the belief's distance from 0.5,

.. math::  \dot s = 2\,r\,(p - p^*), \qquad |s| \le g, \qquad \Delta_t = s\,d(t)

with ``rate`` :math:`r` (m/s) and ``setpoint`` :math:`p^*`: the knife drifts away from
the peel while the belief is above the set point and back toward it while below,
settling where :math:`p = p^*`. The paper's premise is :math:`p^* = 0.5`; a classifier
trained on outcome labels is not calibrated to the boundary, and the belief a blade on a
good path reads is the median belief of the successful training trials
(:attr:`edgecut.medium.MediumClassifier.pulp_belief_`). A sampled
proportional law with a delay of one sample oscillates with period two once the loop
gain :math:`2 g\,\partial p/\partial s` exceeds one; the integral law's gain per tick is
:math:`2 r\,\Delta t\,\partial p / \partial s`, small at 100 Hz.

Safety is always on and every intervention is recorded in :attr:`UncertaintyFeedback.events`:

* :math:`|\Delta_t|` never exceeds the schedule's gain;
* the corrected position stays inside a configurable workspace box;
* a NaN, Inf, stale (same stamp twice) or wrong-length effort never yields a NaN target:
  the controller holds its last valid correction, counts the tick, and after
  ``max_bad_ticks`` such ticks in a row asks the trial to abort;
* an external-force estimate above ``force_limit`` asks the trial to abort.

**Contact-aware belief** (``contact_gain`` :math:`\beta` > 0, off in the paper): the
classifier's log-odds plus :math:`\beta\,\hat F \cdot d(t)`, with :math:`\hat F` the
external force on the tool estimated from the efforts (``force_estimate``). A blade
pressed sideways against the peel is pushed back along :math:`d(t)`, toward the fruit's
centre, and the term reads that push as peel. The classifier, trained on open-loop trials
where the blade meets the peel edge first and never presses it sideways, reads the same
efforts as pulp, and the paper's law then pushes harder (docs/control.md).

Nothing here imports MuJoCo: the same controller runs beside a real arm.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Callable
from typing import Any, Literal, Protocol

import numpy as np
import numpy.typing as npt
from scipy.linalg.lapack import dposv

from edgecut._validation import as_finite_array, check_in_range, check_positive
from edgecut.exceptions import InvalidValueError, ShapeError
from edgecut.medium.filters import _logit, _sigmoid
from edgecut.robot.base import Pose, RobotState, rotation_matrix

__all__ = [
    "BeliefModel",
    "GainSchedule",
    "TwoPhaseSchedule",
    "ConstantSchedule",
    "SideNormalSchedule",
    "RadialSchedule",
    "UncertaintyFeedback",
    "PathRecovery",
    "Frame",
    "jacobian_force_estimate",
]

Frame = Literal["world", "tool"]


class BeliefModel(Protocol):
    """What the controller needs of a classifier (:class:`edgecut.medium.MediumClassifier`)."""

    def proba_one(self, effort: Any, time_index: Any) -> float:
        """Pr(peel) for one effort sample at one time index."""
        ...


class BeliefFilterLike(Protocol):
    """A temporal filter over the per-tick belief (:mod:`edgecut.medium`)."""

    def reset(self) -> None:
        """Forget the past."""
        ...

    def update(self, p: float, dt: float | None = None) -> float:
        """Fold in one belief and return the filtered one."""
        ...


def _unit(v: npt.ArrayLike, name: str) -> np.ndarray:
    arr = as_finite_array(v, name, shape=(3,))
    norm = float(np.linalg.norm(arr))
    if norm < 1e-12:
        raise InvalidValueError(f"{name} must be a non-zero direction; got {arr.tolist()}")
    return arr / norm


def _check_frame(frame: str) -> Frame:
    if frame not in ("world", "tool"):
        raise InvalidValueError(f"frame must be 'world' or 'tool'; got {frame!r}")
    return frame  # type: ignore[return-value]


class GainSchedule(ABC):
    """The time-varying gain :math:`K_t = 2 g d(t)`: a gain ``g`` (m) and a unit direction.

    Args:
        gain: ``g`` >= 0 (m): the correction at Pr(peel) = 1.
        frame: ``"world"``: directions are in the arm's root frame; ``"tool"``: in the
            tool frame, rotated into the root frame by the tool's current orientation.
    """

    def __init__(self, gain: float = 0.01, frame: Frame = "world") -> None:
        self.gain = check_positive(gain, "gain", allow_zero=True)
        self.frame = _check_frame(frame)

    @abstractmethod
    def local_direction(self, phase: float) -> np.ndarray:
        """Unit direction (3,) in the schedule's own frame at path phase ``phase`` in [0, 1]."""

    needs_pose: bool = False
    """Whether :meth:`direction` needs the nominal tool pose (:class:`RadialSchedule`)."""

    def direction(
        self,
        phase: float,
        tool_rotation: np.ndarray | None = None,
        tool_pose: Pose | np.ndarray | None = None,
    ) -> np.ndarray:
        """Unit direction (3,) in the root frame.

        Args:
            phase: Fraction of the nominal path done, in [0, 1].
            tool_rotation: (3, 3) tool orientation; needed when ``frame == "tool"``.
            tool_pose: The nominal tool pose of this tick, a :class:`~edgecut.robot.Pose` or
                its (7,) array; needed when :attr:`needs_pose`.
        """
        d = self.local_direction(phase)
        if self.frame == "tool":
            if tool_rotation is None:
                raise InvalidValueError(
                    "tool_rotation is required for a schedule in the tool frame"
                )
            return np.asarray(tool_rotation) @ d
        return d

    def to_dict(self) -> dict[str, Any]:
        """JSON-safe description."""
        return {"kind": type(self).__name__, "gain": self.gain, "frame": self.frame}


class TwoPhaseSchedule(GainSchedule):
    """The paper's schedule: one direction before the switch phase, another after it.

    In the paper the first half of the scoop (mostly pushing down) is corrected toward the
    fruit's centre and the second half (sliding under the segment) upward, both with a gain
    of 0.01 m.

    Args:
        first: (3,) direction before ``switch``.
        second: (3,) direction from ``switch`` on.
        switch: Path phase in [0, 1] at which the direction changes.
        gain: ``g`` (m).
        frame: Frame of the directions.

    Example:
        >>> s = TwoPhaseSchedule(first=[0, 1, 0], second=[0, 0, 1])
        >>> s.direction(0.2).tolist(), s.direction(0.7).tolist()
        ([0.0, 1.0, 0.0], [0.0, 0.0, 1.0])
    """

    def __init__(
        self,
        first: npt.ArrayLike,
        second: npt.ArrayLike,
        switch: float = 0.5,
        gain: float = 0.01,
        frame: Frame = "world",
    ) -> None:
        super().__init__(gain, frame)
        self.first = _unit(first, "first")
        self.second = _unit(second, "second")
        self.switch = check_in_range(switch, "switch", 0.0, 1.0)

    @classmethod
    def paper(
        cls, toward_center: npt.ArrayLike, gain: float = 0.01, switch: float = 0.5
    ) -> TwoPhaseSchedule:
        """The paper's schedule: toward the fruit's centre (horizontal), then up (+z)."""
        d = as_finite_array(toward_center, "toward_center", shape=(3,))
        d = np.array([d[0], d[1], 0.0])
        return cls(first=d, second=[0.0, 0.0, 1.0], switch=switch, gain=gain, frame="world")

    def local_direction(self, phase: float) -> np.ndarray:  # noqa: D102
        return self.first if phase < self.switch else self.second

    def to_dict(self) -> dict[str, Any]:  # noqa: D102
        return {
            **super().to_dict(),
            "first": self.first.tolist(),
            "second": self.second.tolist(),
            "switch": self.switch,
        }


class ConstantSchedule(GainSchedule):
    """One direction for the whole path.

    Args:
        direction: (3,) direction.
        gain: ``g`` (m).
        frame: Frame of the direction.
    """

    def __init__(
        self, direction: npt.ArrayLike, gain: float = 0.01, frame: Frame = "world"
    ) -> None:
        super().__init__(gain, frame)
        self._direction = _unit(direction, "direction")

    def local_direction(self, phase: float) -> np.ndarray:  # noqa: D102
        return self._direction

    def to_dict(self) -> dict[str, Any]:  # noqa: D102
        return {**super().to_dict(), "direction": self._direction.tolist()}


class SideNormalSchedule(GainSchedule):
    """Along the knife's side normal, the paper's suggested extension.

    The blade's side normal is the tool frame's y axis (:mod:`edgecut.robot.knife`); ``sign``
    picks the side the correction moves the blade toward (+1: +y of the tool, which for the
    scoop of :mod:`edgecut.sim.demonstrator` points away from the peel, toward the pulp).

    Args:
        gain: ``g`` (m).
        sign: +1 or -1.
        axis: (3,) side normal in the tool frame.
    """

    def __init__(self, gain: float = 0.01, sign: int = 1, axis: npt.ArrayLike = (0, 1, 0)) -> None:
        super().__init__(gain, "tool")
        if sign not in (1, -1):
            raise InvalidValueError(f"sign must be +1 or -1; got {sign!r}")
        self._axis = sign * _unit(axis, "axis")

    def local_direction(self, phase: float) -> np.ndarray:  # noqa: D102
        return self._axis

    def to_dict(self) -> dict[str, Any]:  # noqa: D102
        return {**super().to_dict(), "axis": self._axis.tolist()}


class RadialSchedule(GainSchedule):
    """Toward a centre point from a point of the tool: the boundary normal of a round medium.

    The paper corrects along two fixed axes, toward the fruit's centre in the first half of
    the scoop and upward in the second; half-way down, where the path turns under the
    segment, neither is normal to the peel. For a boundary that is (nearly) a sphere about
    ``center``, the direction from the blade's edge to the centre is the boundary's inward
    normal along the whole path: the correction moves the edge straight away from the peel,
    wherever it is. The point is the nominal pose's ``tool_point`` (the knife's edge middle
    for :mod:`edgecut.sim`), so the direction follows the path, not the offset.

    Args:
        center: (3,) centre of the round boundary (root frame, m): for a fruit, the centre
            of its cut face.
        gain: ``g`` (m).
        tool_point: (3,) the point of the tool (tool frame, m) whose direction to the centre
            is used; the tool frame's origin by default.

    Example:
        >>> from edgecut.robot import Pose
        >>> s = RadialSchedule(center=[0.0, 0.0, 0.0])
        >>> s.direction(0.5, tool_pose=Pose.from_array([0, 0, -0.05, 1, 0, 0, 0])).tolist()
        [0.0, 0.0, 1.0]
    """

    needs_pose = True

    def __init__(
        self,
        center: npt.ArrayLike,
        gain: float = 0.01,
        tool_point: npt.ArrayLike = (0.0, 0.0, 0.0),
    ) -> None:
        super().__init__(gain, "world")
        self.center = as_finite_array(center, "center", shape=(3,))
        self.tool_point = as_finite_array(tool_point, "tool_point", shape=(3,))

    def local_direction(self, phase: float) -> np.ndarray:  # noqa: D102
        raise InvalidValueError(
            "RadialSchedule's direction depends on where the tool is: call "
            "direction(phase, tool_pose=...) with the nominal tool pose"
        )

    def direction(  # noqa: D102
        self,
        phase: float,
        tool_rotation: np.ndarray | None = None,
        tool_pose: Pose | np.ndarray | None = None,
    ) -> np.ndarray:
        if tool_pose is None:
            self.local_direction(phase)  # raises, naming what is missing
        if isinstance(tool_pose, Pose):
            position, quaternion = tool_pose.position, tool_pose.quaternion
        else:  # a (7,) pose array, as the controller has it: normalised as Pose does
            arr = np.asarray(tool_pose, dtype=np.float64)
            if arr.shape != (7,):
                raise ShapeError(f"tool_pose must be a Pose or a (7,) array; got {arr.shape}")
            q = arr[3:]
            position, quaternion = arr[:3], q / math.sqrt(float(q @ q))
        point = position + rotation_matrix(quaternion) @ self.tool_point
        v = self.center - point
        norm = math.sqrt(float(v @ v))
        if norm < 1e-9:
            raise InvalidValueError(
                f"RadialSchedule: the tool point {point.tolist()} is at the centre "
                f"{self.center.tolist()}; the direction to it is undefined"
            )
        return v / norm

    def to_dict(self) -> dict[str, Any]:  # noqa: D102
        return {
            **super().to_dict(),
            "center": self.center.tolist(),
            "tool_point": self.tool_point.tolist(),
        }


class UncertaintyFeedback:
    """The paper's correction law with its safety limits (see the module docstring).

    Args:
        classifier: Anything with ``proba_one(effort, time_index) -> Pr(peel)``.
        schedule: The gain schedule ``K_t``.
        belief_filter: Optional temporal filter over the belief (off in the paper).
        workspace: ``(low, high)`` corners (3,) of the box (root frame, m) the corrected
            position must stay in; ``None`` for no box.
        max_bad_ticks: Consecutive ticks of NaN, Inf, stale or wrong-length efforts after
            which the trial is aborted (>= 1).
        force_limit: External force (N) above which the trial is aborted; needs
            ``force_estimate``. ``None`` disables the check.
        force_estimate: ``f(state) -> (3,) force (N)`` on the tool, e.g. from the efforts
            through the arm's Jacobian (:func:`jacobian_force_estimate`).
        n_joints: Number of joints the classifier was trained on.
        name: Name recorded in trial records.
        law: ``"proportional"`` (the paper's) or ``"integral"`` (the boundary servo of the
            module docstring).
        rate: ``r`` (m/s), the integral law's speed at ``p = 1``; required by it.
        setpoint: ``p*``, the belief that gives no correction (default 0.5, the paper's), in
            (0, 1): the integral law steers to it; the proportional law's offset is
            ``2 g (p - p*)``, clamped to the gain.
        contact_gain: ``β`` (1/N) >= 0: log-odds added per newton of estimated external
            force along the schedule's direction (the contact-aware belief of the module
            docstring); needs ``force_estimate``. 0, the paper's, leaves it off.

    Raises:
        InvalidValueError: If the classifier has no ``proba_one``, a limit is out of range,
            or the workspace box is empty.
    """

    def __init__(
        self,
        classifier: BeliefModel,
        schedule: GainSchedule,
        *,
        belief_filter: BeliefFilterLike | None = None,
        workspace: tuple[npt.ArrayLike, npt.ArrayLike] | None = None,
        max_bad_ticks: int = 5,
        force_limit: float | None = None,
        force_estimate: Callable[[RobotState], np.ndarray] | None = None,
        n_joints: int = 7,
        name: str = "paper",
        law: Literal["proportional", "integral"] = "proportional",
        rate: float | None = None,
        setpoint: float = 0.5,
        contact_gain: float = 0.0,
    ) -> None:
        self.setpoint = check_in_range(setpoint, "setpoint", 1e-6, 1.0 - 1e-6)
        if law not in ("proportional", "integral"):
            raise InvalidValueError(f"law must be 'proportional' or 'integral'; got {law!r}")
        if law == "integral":
            if rate is None:
                raise InvalidValueError("law='integral' needs rate (m/s); got None")
            rate = check_positive(rate, "rate")
        self.law = law
        self.rate = rate
        if not callable(getattr(classifier, "proba_one", None)):
            raise InvalidValueError(
                "classifier must have a proba_one(effort, time_index) method; got "
                f"{type(classifier).__name__}"
            )
        if not isinstance(schedule, GainSchedule):
            raise InvalidValueError(
                f"schedule must be a GainSchedule; got {type(schedule).__name__}"
            )
        trained = getattr(classifier, "n_joints_", None)
        if trained is not None and int(trained) != int(n_joints):
            raise ShapeError(
                f"classifier was trained on {trained} joints; the robot has n_joints={n_joints}"
            )
        self.classifier = classifier
        self.schedule = schedule
        self.belief_filter = belief_filter
        if workspace is None:
            self._low = np.full(3, -np.inf)
            self._high = np.full(3, np.inf)
        else:
            low = as_finite_array(workspace[0], "workspace[0]", shape=(3,))
            high = as_finite_array(workspace[1], "workspace[1]", shape=(3,))
            if np.any(low >= high):
                raise InvalidValueError(
                    f"workspace must have low < high on every axis; got low={low.tolist()}, "
                    f"high={high.tolist()}"
                )
            self._low, self._high = low, high
        self._boxed = bool(np.any(np.isfinite(self._low)) or np.any(np.isfinite(self._high)))
        if (
            isinstance(max_bad_ticks, bool)
            or not isinstance(max_bad_ticks, int)
            or max_bad_ticks < 1
        ):
            raise InvalidValueError(f"max_bad_ticks must be an int >= 1; got {max_bad_ticks!r}")
        self.max_bad_ticks = max_bad_ticks
        self.force_limit = (
            None if force_limit is None else check_positive(force_limit, "force_limit")
        )
        if self.force_limit is not None and force_estimate is None:
            raise InvalidValueError("force_limit needs a force_estimate function")
        self.contact_gain = check_positive(contact_gain, "contact_gain", allow_zero=True)
        if self.contact_gain > 0.0 and force_estimate is None:
            raise InvalidValueError(
                f"contact_gain={self.contact_gain!r} needs a force_estimate function, e.g. "
                "edgecut.control.jacobian_force_estimate(arm)"
            )
        self.force_estimate = force_estimate
        self.n_joints = int(n_joints)
        self.name = name
        self.reset()

    def reset(self) -> None:
        """Start a new trial: zero correction, no events."""
        self._offset = np.zeros(3)
        self._belief = 0.5
        self._s = 0.0
        self._last_t: float | None = None
        self._last_stamp: int | None = None
        self._bad_run = 0
        self.bad_ticks = 0
        self.clamped_ticks = 0
        self.events: list[dict[str, Any]] = []
        self.abort_reason: str | None = None
        if self.belief_filter is not None:
            self.belief_filter.reset()

    def _event(self, t: float, what: str, **extra: Any) -> None:
        self.events.append({"t": float(t), "what": what, **extra})

    def _bad(self, state: RobotState, why: str) -> tuple[np.ndarray, float]:
        self.bad_ticks += 1
        self._bad_run += 1
        self._event(state.t, "held_correction", reason=why)
        if self._bad_run >= self.max_bad_ticks and self.abort_reason is None:
            self.abort_reason = (
                f"{self._bad_run} ticks in a row of unusable efforts (last: {why}); "
                f"max_bad_ticks={self.max_bad_ticks}"
            )
            self._event(state.t, "abort", reason=self.abort_reason)
        return self._offset.copy(), self._belief

    def _direction(self, phase: float, state: RobotState, nominal: np.ndarray) -> np.ndarray:
        """The schedule's direction at this tick (the tool's rotation or the nominal pose)."""
        rot = state.tool_pose.matrix if self.schedule.frame == "tool" else None
        return self.schedule.direction(phase, rot, nominal if self.schedule.needs_pose else None)

    def belief(self, effort: np.ndarray, time_index: int, contact: float = 0.0) -> float:
        """Pr(peel) from the classifier, plus ``contact`` log-odds, through the filter if any."""
        p = float(self.classifier.proba_one(effort, time_index))
        if contact != 0.0 and 0.0 < p < 1.0:
            p = _sigmoid(_logit(p) + contact)
        if self.belief_filter is not None:
            p = float(self.belief_filter.update(p))
        return p

    def correct(
        self, time_index: int, phase: float, state: RobotState, nominal: np.ndarray
    ) -> tuple[np.ndarray, float]:
        """The correction for this tick.

        Args:
            time_index: Snapshot index 0..23 of the classifier's time feature.
            phase: Fraction of the nominal path done, in [0, 1].
            state: The robot's latest state (efforts, tool pose, stamp).
            nominal: (7,) nominal tool pose of this tick (root frame).

        Returns:
            ``(offset, belief)``: the (3,) position correction (m), finite and within the
            limits, and the belief used (the last valid one when the efforts were unusable).
        """
        effort = np.asarray(state.effort, dtype=np.float64)
        if effort.shape != (self.n_joints,):
            return self._bad(state, f"effort of shape {effort.shape}, expected ({self.n_joints},)")
        # A finite sum means every element is finite (NaN and Inf propagate); only a sum
        # that is not (an overflow, or a bad element) needs the element-wise check.
        if not math.isfinite(sum(effort.tolist())) and not np.all(np.isfinite(effort)):
            return self._bad(state, "non-finite effort")
        if self._last_stamp is not None and state.stamp == self._last_stamp:
            return self._bad(state, f"stale effort (stamp {state.stamp} seen twice)")
        self._last_stamp = state.stamp
        force = None
        if self.force_estimate is not None and (
            self.force_limit is not None or self.contact_gain > 0.0
        ):
            force = np.asarray(self.force_estimate(state), dtype=np.float64)
            if force.shape != (3,) or not math.isfinite(float(force.sum())):
                return self._bad(state, f"unusable force estimate {force.tolist()}")
        if self.force_limit is not None and force is not None:
            fmag = math.sqrt(float(force @ force))
            if fmag > self.force_limit and self.abort_reason is None:
                self.abort_reason = (
                    f"external force estimate {fmag:.1f} N above force_limit "
                    f"{self.force_limit:.1f} N"
                )
                self._event(state.t, "abort", reason=self.abort_reason)
                return self._offset.copy(), self._belief
        d = self._direction(float(phase), state, nominal)
        contact = 0.0
        if self.contact_gain > 0.0 and force is not None:
            contact = self.contact_gain * float(force @ d)
        try:
            p = self.belief(effort, int(time_index), contact)
        except InvalidValueError as exc:
            return self._bad(state, f"classifier refused the input: {exc}")
        if not math.isfinite(p):
            return self._bad(state, "non-finite belief")
        self._bad_run = 0
        clamped = False
        if not 0.0 <= p <= 1.0:  # a broken classifier: a probability outside [0, 1]
            p = min(max(p, 0.0), 1.0)
            clamped = True
        gain = self.schedule.gain
        if self.law == "proportional":
            # |offset| <= gain: for the paper's set point 0.5 since p is in [0, 1], else clamped.
            offset = min(max(2.0 * gain * (p - self.setpoint), -gain), gain) * d
        else:
            t = float(state.t)
            dt = 0.0 if self._last_t is None else min(max(t - self._last_t, 0.0), 0.1)
            self._last_t = t
            assert self.rate is not None
            s_new = self._s + 2.0 * self.rate * dt * (p - self.setpoint)
            self._s = min(max(s_new, -gain), gain)
            offset = self._s * d
        if self._boxed:
            target = np.asarray(nominal[:3], dtype=np.float64) + offset
            boxed = np.clip(target, self._low, self._high)
            if np.any(boxed != target):
                offset = boxed - np.asarray(nominal[:3], dtype=np.float64)
                clamped = True
        if clamped:
            self.clamped_ticks += 1
            self._event(state.t, "clamped_correction", offset=offset.tolist())
        self._offset = offset
        self._belief = p
        return offset.copy(), p

    def to_dict(self) -> dict[str, Any]:
        """JSON-safe description of the controller's settings."""
        return {
            "name": self.name,
            "schedule": self.schedule.to_dict(),
            "filter": None if self.belief_filter is None else type(self.belief_filter).__name__,
            "workspace": [self._low.tolist(), self._high.tolist()],
            "max_bad_ticks": self.max_bad_ticks,
            "force_limit": self.force_limit,
            "law": self.law,
            "rate": self.rate,
            "setpoint": self.setpoint,
            "contact_gain": self.contact_gain,
        }


class PathRecovery:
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
        if not isinstance(inner, UncertaintyFeedback):
            raise InvalidValueError(
                f"inner must be an UncertaintyFeedback; got {type(inner).__name__}"
            )
        self.inner = inner
        self.trigger = check_in_range(trigger, "trigger", 1e-6, 1.0 - 1e-6)
        self.trigger_time = check_positive(trigger_time, "trigger_time", allow_zero=True)
        self.back_time = check_positive(back_time, "back_time")
        self.bias = check_positive(bias, "bias", allow_zero=True)
        if isinstance(max_tries, bool) or not isinstance(max_tries, int) or max_tries < 0:
            raise InvalidValueError(f"max_tries must be an int >= 0; got {max_tries!r}")
        self.max_tries = max_tries
        self.name = inner.name
        self.reset()

    @property
    def events(self) -> list[dict[str, Any]]:
        """The inner controller's events and the retreats."""
        return self.inner.events

    @property
    def abort_reason(self) -> str | None:
        """The inner controller's abort request."""
        return self.inner.abort_reason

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
                self.inner._event(t, "re_enter", bias=self._bias)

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
                self.inner._event(t, "retreat", belief=p, attempt=self.tries)
        if self._bias > 0.0:
            d = self.inner._direction(float(phase), state, nominal)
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


def jacobian_force_estimate(arm: Any) -> Callable[[RobotState], np.ndarray]:
    """External force on the tool from the efforts: ``F = -(J Jᵀ)⁻¹ J τ`` (linear part, N).

    With the arm counterbalanced and moving slowly, the motors' efforts balance the force the
    world exerts on the tool, ``τ ≈ -Jᵀ F``; this inverts that map in the least-squares
    sense and returns ``F``, the force *on* the tool (a blade pressed against a wall reads
    the wall's push). ``arm`` is an :class:`edgecut.robot.ArmModel`.
    """

    def estimate(state: RobotState) -> np.ndarray:
        jac = arm.jacobian(state.q)
        tau = np.asarray(state.effort, dtype=np.float64)
        # The normal equations by LAPACK's Cholesky solver (a microsecond, against 18 for
        # an SVD); a singular posture (info != 0) falls back to the least-squares solution.
        _, wrench, info = dposv(jac @ jac.T, jac @ tau)
        if info != 0:
            wrench = np.linalg.lstsq(jac.T, tau, rcond=None)[0]
        return -np.asarray(wrench[:3])

    return estimate
