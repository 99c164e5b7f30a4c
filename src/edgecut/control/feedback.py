r"""The uncertainty-driven correction of the paper, its safety limits and its contact-aware belief.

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
from collections.abc import Callable
from typing import Any, Literal, Protocol

import numpy as np
import numpy.typing as npt

from edgecut._validation import as_finite_array, check_in_range, check_positive
from edgecut.control.compiled import FastCorrection, fast_path
from edgecut.control.pi import PIGains
from edgecut.control.schedules import GainSchedule
from edgecut.exceptions import InvalidValueError, ShapeError
from edgecut.medium.filters import logit, sigmoid
from edgecut.robot.base import RobotState

__all__ = ["BeliefModel", "BeliefFilterLike", "UncertaintyFeedback"]

_KERNEL = object()
"""``tick_direction``'s mark: the compiled tick's ``out[6:9]`` holds the direction."""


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


def check_parts(classifier: Any, schedule: Any) -> None:
    """Refuse a classifier without ``proba_one`` or a schedule that is no gain schedule.

    The checks every controller built on a belief and a schedule makes first (this one,
    :class:`~edgecut.control.learned.PolicyController`).

    Raises:
        InvalidValueError: Naming the argument, what was expected and what came.
    """
    if not callable(getattr(classifier, "proba_one", None)):
        raise InvalidValueError(
            "classifier must have a proba_one(effort, time_index) method; got "
            f"{type(classifier).__name__}"
        )
    if not isinstance(schedule, GainSchedule):
        raise InvalidValueError(f"schedule must be a GainSchedule; got {type(schedule).__name__}")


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
        law: ``"proportional"`` (the paper's), ``"integral"`` (the boundary servo of the
            module docstring) or ``"pi"`` (the asymmetric PI law of
            :mod:`edgecut.control.pi`, with ``pi``).
        rate: ``r`` (m/s), the integral law's speed at ``p = 1``; required by it.
        setpoint: ``p*``, the belief that gives no correction (default 0.5, the paper's), in
            (0, 1): the integral law steers to it; the proportional law's offset is
            ``2 g (p - p*)``, clamped to the gain.
        contact_gain: ``β`` (1/N) >= 0: log-odds added per newton of estimated external
            force along the schedule's direction (the contact-aware belief of the module
            docstring); needs ``force_estimate``. 0, the paper's, leaves it off.
        pi: The gains of ``law="pi"`` (:class:`~edgecut.control.pi.PIGains`); required
            by it and refused by the other laws.
        compiled: The tick in one compiled call where the parts allow it
            (:mod:`edgecut.control.compiled`; ``None``, the default), or always the Python
            path (``False``, the reference; the two give the same corrections to the bit).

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
        law: Literal["proportional", "integral", "pi"] = "proportional",
        rate: float | None = None,
        setpoint: float = 0.5,
        contact_gain: float = 0.0,
        pi: PIGains | None = None,
        compiled: bool | None = None,
    ) -> None:
        self.setpoint = check_in_range(setpoint, "setpoint", 1e-6, 1.0 - 1e-6)
        if law not in ("proportional", "integral", "pi"):
            raise InvalidValueError(f"law must be 'proportional', 'integral' or 'pi'; got {law!r}")
        if law == "integral":
            if rate is None:
                raise InvalidValueError("law='integral' needs rate (m/s); got None")
            rate = check_positive(rate, "rate")
        if law == "pi" and not isinstance(pi, PIGains):
            raise InvalidValueError(f"law='pi' needs pi=PIGains(...); got {type(pi).__name__}")
        if law != "pi" and pi is not None:
            raise InvalidValueError(f"pi gains are for law='pi'; got law={law!r}")
        self.law = law
        self.rate = rate
        self.pi = pi
        check_parts(classifier, schedule)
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
        self.boxed = bool(np.any(np.isfinite(self._low)) or np.any(np.isfinite(self._high)))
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
        self.compiled = compiled is not False
        self.reset()

    def reset(self) -> None:
        """Start a new trial: zero correction, no events."""
        self._offset = np.zeros(3)
        self._belief = 0.5
        self._s = 0.0
        self._last_t: float | None = None
        self._last_stamp: int | None = None
        self._bad_run = 0
        self._tick_direction: Any = None
        self.bad_ticks = 0
        self.clamped_ticks = 0
        self.events: list[dict[str, Any]] = []
        self.abort_reason: str | None = None
        if self.belief_filter is not None:
            self.belief_filter.reset()
        # Laid out at each trial's start, so a classifier refitted in between is used.
        self._fast = fast_path(self) if self.compiled else None

    def record_event(self, t: float, what: str, **extra: Any) -> None:
        """Record an intervention at time ``t`` [s] in :attr:`events` (a wrapper's too)."""
        self.events.append({"t": float(t), "what": what, **extra})

    def _bad(self, state: RobotState, why: str) -> tuple[np.ndarray, float]:
        self.bad_ticks += 1
        self._bad_run += 1
        self.record_event(state.t, "held_correction", reason=why)
        if self._bad_run >= self.max_bad_ticks and self.abort_reason is None:
            self.abort_reason = (
                f"{self._bad_run} ticks in a row of unusable efforts (last: {why}); "
                f"max_bad_ticks={self.max_bad_ticks}"
            )
            self.record_event(state.t, "abort", reason=self.abort_reason)
        return self._offset.copy(), self._belief

    @property
    def tick_direction(self) -> tuple[float, float, float] | None:
        """The unit direction (3 floats) the last :meth:`correct` used, or ``None``.

        ``None`` when that tick was not corrected (unusable efforts held the last
        correction) or before any. A wrapper that works along the same direction
        (:class:`~edgecut.control.memory.FruitMemory`) reads it rather than working it out
        again: the same numbers, to the bit, at no cost to the tick.
        """
        d = self._tick_direction
        if d is _KERNEL:
            assert self._fast is not None
            x, y, z = self._fast.out[6:9].tolist()
            return (x, y, z)
        return d

    def direction(self, phase: float, state: RobotState, nominal: np.ndarray) -> np.ndarray:
        """The schedule's direction at this tick (the tool's rotation or the nominal pose)."""
        rot = state.tool_pose.matrix if self.schedule.frame == "tool" else None
        return self.schedule.direction(phase, rot, nominal if self.schedule.needs_pose else None)

    def belief(self, effort: np.ndarray, time_index: int, contact: float = 0.0) -> float:
        """Pr(peel) from the classifier, plus ``contact`` log-odds, through the filter if any."""
        p = float(self.classifier.proba_one(effort, time_index))
        if contact != 0.0 and 0.0 < p < 1.0:
            p = sigmoid(logit(p) + contact)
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
        self._tick_direction = None
        if self._fast is not None:
            done = self._correct_fast(self._fast, time_index, phase, state, nominal)
            if done is not None:
                return done
        return self._correct(time_index, phase, state, nominal)

    def _correct_fast(
        self, fast: FastCorrection, time_index: int, phase: float, state: RobotState, nominal: Any
    ) -> tuple[np.ndarray, float] | None:
        """The tick in one compiled call; ``None`` leaves it to the Python path, unchanged."""
        effort = state.effort
        if (
            type(effort) is not np.ndarray
            or effort.dtype != np.float64
            or effort.shape != (fast.n_raw,)
            or type(nominal) is not np.ndarray
            or nominal.dtype != np.float64
            or nominal.shape != (7,)
            or type(time_index) is not int
            or (self._last_stamp is not None and state.stamp == self._last_stamp)
        ):
            return None
        k = time_index - fast.t0
        if not 0 <= k < len(fast.intercepts):
            return None
        t = float(state.t)
        since = 0.0 if self._last_t is None else t - self._last_t
        if fast(k, float(phase), state.q, effort, nominal, self._s, since) != 0:
            return None
        out = fast.out
        if self.force_limit is not None and out[5] > self.force_limit and self.abort_reason is None:
            return None
        self._last_stamp = state.stamp
        if self.belief_filter is not None:  # the kernel stopped at the belief: filter, law
            p = float(self.belief_filter.update(float(out[3])))
            return self._finish(p, phase, state, nominal, out[:3].copy())
        self._bad_run = 0
        if self.law != "proportional":
            self._last_t = t
            self._s = float(out[4])
        self._offset = out[:3].copy()
        self._belief = p = float(out[3])
        self._tick_direction = _KERNEL  # out[6:9], read only if asked (tick_direction)
        return self._offset.copy(), p

    def _correct(
        self, time_index: int, phase: float, state: RobotState, nominal: np.ndarray
    ) -> tuple[np.ndarray, float]:
        """The Python path of :meth:`correct`: the reference, and every faulty tick."""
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
            if force.shape != (3,) or not math.isfinite(sum(force.tolist())):
                return self._bad(state, f"unusable force estimate {force.tolist()}")
            # Scalar arithmetic on 3-vectors (numpy's per-call cost is the tick's); the
            # products summed in this order are what ``@`` gives, to the bit.
            fx, fy, fz = force.tolist()
        if self.force_limit is not None and force is not None:
            fmag = math.sqrt(fx * fx + fy * fy + fz * fz)
            if fmag > self.force_limit and self.abort_reason is None:
                self.abort_reason = (
                    f"external force estimate {fmag:.1f} N above force_limit "
                    f"{self.force_limit:.1f} N"
                )
                self.record_event(state.t, "abort", reason=self.abort_reason)
                return self._offset.copy(), self._belief
        d = self.direction(float(phase), state, nominal)
        dx, dy, dz = d.tolist()
        contact = 0.0
        if self.contact_gain > 0.0 and force is not None:
            contact = self.contact_gain * (fx * dx + fy * dy + fz * dz)
        try:
            p = self.belief(effort, int(time_index), contact)
        except InvalidValueError as exc:
            return self._bad(state, f"classifier refused the input: {exc}")
        return self._finish(p, phase, state, nominal, d)

    def _finish(
        self, p: float, phase: float, state: RobotState, nominal: np.ndarray, d: np.ndarray
    ) -> tuple[np.ndarray, float]:
        """From the belief ``p`` and the direction ``d`` on: the law, the limits, the events."""
        if not math.isfinite(p):
            return self._bad(state, "non-finite belief")
        dx, dy, dz = d.tolist()
        self._tick_direction = (dx, dy, dz)
        self._bad_run = 0
        clamped = False
        if not 0.0 <= p <= 1.0:  # a broken classifier: a probability outside [0, 1]
            p = min(max(p, 0.0), 1.0)
            clamped = True
        gain = self.schedule.gain
        if self.law == "proportional":
            # |offset| <= gain: for the paper's set point 0.5 since p is in [0, 1], else clamped.
            s = min(max(2.0 * gain * (p - self.setpoint), -gain), gain)
            offset = np.array((s * dx, s * dy, s * dz))  # ``s * d``, to the bit
        else:
            # The integral and PI laws: the time since the last correction.
            t = float(state.t)
            since = 0.0 if self._last_t is None else t - self._last_t
            self._last_t = t
            if self.law == "pi":
                assert self.pi is not None
                s, self._s = self.pi.step(self._s, p - self.setpoint, since, float(phase), gain)
                offset = np.array((s * dx, s * dy, s * dz))
            else:
                dt = min(max(since, 0.0), 0.1)
                assert self.rate is not None
                s_new = self._s + 2.0 * self.rate * dt * (p - self.setpoint)
                self._s = s = min(max(s_new, -gain), gain)
                offset = np.array((s * dx, s * dy, s * dz))
        if self.boxed:
            target = np.asarray(nominal[:3], dtype=np.float64) + offset
            boxed = np.clip(target, self._low, self._high)
            if np.any(boxed != target):
                offset = boxed - np.asarray(nominal[:3], dtype=np.float64)
                clamped = True
        if clamped:
            self.clamped_ticks += 1
            self.record_event(state.t, "clamped_correction", offset=offset.tolist())
        self._offset = offset
        self._belief = p
        return offset.copy(), p

    def entry_offset(self, state: RobotState, start: np.ndarray) -> np.ndarray | None:
        """The offset (3,) the blade takes over the path's first segment, or ``None``.

        Asked once by :func:`~edgecut.trial.trial_steps` in the paper's loop, before the
        first correction: ``law="pi"`` with ``pi.entry_bias > 0`` moves the blade that far
        away from the peel along the schedule's direction at the start pose, and starts
        its integrator there. ``None`` for every other law (the paper's loop unchanged).
        """
        if self.law != "pi" or self.pi is None or self.pi.entry_bias <= 0.0:
            return None
        bias = min(self.pi.entry_bias, self.schedule.gain)
        d = self.direction(0.0, state, np.asarray(start, dtype=np.float64))
        self._s = bias
        self._offset = bias * d
        return self._offset.copy()

    def clamp_state(self, low: float, high: float) -> None:
        """Clamp the integral and PI laws' state (the offset ``s_I``, m) into ``[low, high]``.

        A wrapper that clamps this law's offset (:class:`~edgecut.control.memory.FruitMemory`
        keeps it inside a corridor) clamps the integrator with it, so that it cannot wind
        up beyond what is commanded (the anti-windup of :mod:`edgecut.control.pi`). The
        proportional law has no state: nothing changes.
        """
        if self.law != "proportional" and low <= high:
            self._s = min(max(self._s, float(low)), float(high))

    def to_dict(self) -> dict[str, Any]:
        """JSON-safe description of the controller's settings (``pi`` only for that law)."""
        out = {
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
        if self.pi is not None:
            out["pi"] = self.pi.to_dict()
        return out
