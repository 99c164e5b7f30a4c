r"""The correction of one tick in one compiled call: :class:`UncertaintyFeedback`'s fast path.

At 1 kHz the controller's arithmetic is a few hundred floating-point operations; in Python
each of the dozen numpy calls on 3- and 7-vectors it took cost more than all of them. For
the configurations the improved controllers use, :func:`correction` does the whole tick in
Numba: the force on the tool from the efforts (:func:`edgecut.robot.compiled_force.tool_force`),
the schedule's direction (a fixed world direction, or the radial one of
:class:`~edgecut.control.RadialSchedule`), the classifier's logistic model at the time index
(its folded table, :meth:`edgecut.medium.MediumClassifier.proba_one`), the contact term, and
the law (proportional, integral or the PI law of :mod:`edgecut.control.pi`; a controller
with a belief filter has the kernel stop at the belief and runs the filter and the law in
Python), in the order
and with the operations of the Python path, which stays the reference: the two agree to
the bit on every input the fast path takes (``tests/test_control_compiled.py``).

The kernel changes nothing: it returns a status, and on anything but a clean tick (a
non-finite effort, a singular posture, a force that is not finite, a tool point at the
centre, a non-finite belief) :meth:`UncertaintyFeedback.correct` runs the Python path for
that tick, which records the event and holds the correction exactly as before.
:func:`fast_path` says whether a controller's parts allow the fast path at all (no
workspace box, a world-frame schedule, a :class:`MediumClassifier` with a folded
table, a compiled force estimate on an arm that does not carry its weight, or none).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import njit

from edgecut.control.schedules import GainSchedule, RadialSchedule, radial_direction
from edgecut.medium.classifier import MediumClassifier
from edgecut.robot.compiled_force import tool_force

__all__ = ["FastCorrection", "correction", "fast_path"]

#: ``correction``'s statuses: a clean tick, or the reason to run the Python path.
OK, BAD_EFFORT, SINGULAR, BAD_FORCE, AT_CENTRE, BAD_BELIEF = 0, 1, 2, 3, 4, 5
#: ``law`` codes.
PROPORTIONAL, INTEGRAL, PI = 0, 1, 2
#: Slots of ``params``: the controller's constants.
(_CONTACT, _GAIN, _SETPOINT, _LAW, _RATE, _BACK_GAIN, _APPROACH_GAIN, _BACK_RATE) = range(8)
(_APPROACH_RATE, _END_CAP, _END_PHASE, _MAX_DT, _ENTRY_BIAS, _ENTRY_PHASE) = range(8, 14)
N_PARAMS = 14


@njit(cache=True, nogil=True)
def _sigmoid(u: float) -> float:
    if u >= 0.0:
        return 1.0 / (1.0 + math.exp(-u))
    e = math.exp(u)
    return e / (1.0 + e)


@njit(cache=True, nogil=True)
def correction(
    effort: np.ndarray,
    a: float,
    g: np.ndarray,
    use_force: bool,
    fn: np.ndarray,
    model: int,
    data: int,
    site_id: int,
    q: np.ndarray,
    force_arrays: tuple[np.ndarray, ...],
    radial: bool,
    center: np.ndarray,
    tool_point: np.ndarray,
    nominal: np.ndarray,
    direction: np.ndarray,
    params: np.ndarray,
    s_i: float,
    since: float,
    phase: float,
    belief_only: bool,
    force: np.ndarray,
    out: np.ndarray,
) -> int:
    """One tick's correction into ``out`` = ``[offset (3), belief, s, |force|, d (3)]``.

    Args:
        effort: (n,) joint efforts.
        a: The classifier's intercept at this time index.
        g: Its (n,) weights at this time index.
        use_force: Whether to estimate the force (the contact term or the force limit).
        fn: :func:`tool_force`'s MuJoCo function table.
        model: The arm model's ``MjModel`` address.
        data: Its private ``MjData`` address.
        site_id: The tool site.
        q: (n,) joint positions the efforts were read at.
        force_arrays: :func:`tool_force`'s work arrays.
        radial: The direction from ``nominal``'s ``tool_point`` to ``center``; else
            ``direction``.
        center: (3,) the radial schedule's centre.
        tool_point: (3,) its point in the tool frame.
        nominal: (7,) the nominal tool pose.
        direction: (3,) a unit world direction (when not ``radial``).
        params: (:data:`N_PARAMS`,) the controller's constants (see the slot names).
        s_i: The law's state: the integrator (m).
        since: Seconds since the last correction.
        phase: Fraction of the nominal path done.
        belief_only: Stop at the belief, ``out`` = ``[d (3), belief, -, |force|]``: a
            controller with a belief filter runs the filter and the law in Python.
        force: (3,) work array: the force estimate.
        out: (9,) result (``d``, the tick's unit direction, unset with ``belief_only``).

    Returns:
        A status: :data:`OK` or the reason the Python path must take the tick.
    """
    total = 0.0
    for v in effort:
        total += v
    if not math.isfinite(total):
        return BAD_EFFORT
    fx = fy = fz = 0.0
    if use_force:
        qpos, qadr, dadr, root4, jacp, jacr, jac, work = force_arrays
        if not tool_force(
            fn, model, data, site_id, q, effort, qpos, qadr, dadr, root4, jacp, jacr, jac, work,
            force,
        ):  # fmt: skip
            return SINGULAR
        fx, fy, fz = force[0], force[1], force[2]
        if not math.isfinite(fx + fy + fz):
            return BAD_FORCE
        out[5] = math.sqrt(fx * fx + fy * fy + fz * fz)
    if radial:
        if not radial_direction(center, tool_point, nominal, out, True):
            return AT_CENTRE
        dx, dy, dz = out[0], out[1], out[2]
    else:
        dx, dy, dz = direction[0], direction[1], direction[2]
    contact = params[_CONTACT] * (fx * dx + fy * dy + fz * dz) if use_force else 0.0
    u = 0.0
    for i in range(g.shape[0]):
        u += g[i] * effort[i]
    if not math.isfinite(a + u):  # proba_one refuses it
        return BAD_BELIEF
    p = _sigmoid(a + u)
    if contact != 0.0 and 0.0 < p < 1.0:
        p = _sigmoid(math.log(p / (1.0 - p)) + contact)
    if not math.isfinite(p):
        return BAD_BELIEF
    if belief_only:
        out[0], out[1], out[2], out[3] = dx, dy, dz, p
        return OK
    gain, e, law = params[_GAIN], p - params[_SETPOINT], params[_LAW]
    if law == PROPORTIONAL:
        s = min(max(2.0 * gain * e, -gain), gain)
    elif law == INTEGRAL:
        dt = min(max(since, 0.0), 0.1)
        s_i = min(max(s_i + 2.0 * params[_RATE] * dt * e, -gain), gain)
        s = s_i
    else:  # PIGains.step
        up = e > 0.0
        dt = min(max(since, 0.0), params[_MAX_DT])
        rate = params[_BACK_RATE] if up else params[_APPROACH_RATE]
        floor = min(params[_ENTRY_BIAS], gain) if phase < params[_ENTRY_PHASE] else -gain
        s_i = min(max(s_i + rate * e * dt, floor), gain)
        k = params[_BACK_GAIN] if up else params[_APPROACH_GAIN]
        limit = min(params[_END_CAP], gain) if phase >= params[_END_PHASE] else gain
        s = min(max(s_i + k * e, max(floor, -limit)), limit)
    out[0], out[1], out[2] = s * dx, s * dy, s * dz
    out[3], out[4] = p, s_i
    out[6], out[7], out[8] = dx, dy, dz
    return OK


class FastCorrection:
    """A controller's parts laid out for :func:`correction` (see :func:`fast_path`)."""

    def __init__(self, controller: Any, force_args: tuple[Any, ...] | None) -> None:
        t0, n_raw, table, _ = controller.classifier.folded_table
        self.t0 = int(t0)
        self.intercepts = [float(row[0]) for row in table]
        self.weights = [np.asarray(row[2], dtype=np.float64) for row in table]
        self.n_raw = int(n_raw)
        self.use_force = force_args is not None and (
            controller.force_limit is not None or controller.contact_gain > 0.0
        )
        dummy = np.zeros(1)
        if force_args is None:  # never used, but typed as the real ones: one compilation
            ints, mat = np.zeros(1, dtype=np.int64), np.zeros((1, 1))
            arrays = (dummy, ints, ints, mat, mat, mat, mat, dummy)
            force_args = (np.zeros(1, dtype=np.uint64), 0, 0, 0, arrays)
        self.fn, self.model, self.data, self.site_id, self.force_arrays = force_args
        schedule = controller.schedule
        self.radial = isinstance(schedule, RadialSchedule)
        self.center = schedule.center if self.radial else dummy
        self.tool_point = schedule.tool_point if self.radial else dummy
        self.schedule = schedule
        pi = controller.pi
        law = {"proportional": PROPORTIONAL, "integral": INTEGRAL, "pi": PI}[controller.law]
        self.params = np.zeros(N_PARAMS)
        self.params[:] = [
            controller.contact_gain,
            schedule.gain,
            controller.setpoint,
            law,
            controller.rate or 0.0,
            *(
                (pi.back_gain, pi.approach_gain, pi.back_rate, pi.approach_rate, pi.end_cap)
                if pi is not None
                else (0.0,) * 5
            ),
            *((pi.end_phase, pi.max_dt, pi.entry_bias, pi.entry_phase) if pi else (0.0,) * 4),
        ]
        self.out = np.zeros(9)
        # correction's arguments, the tick's own ones (0-2, 8, 13, 14, 16-18) set per call
        self._args: list[Any] = [
            dummy, 0.0, dummy, self.use_force, self.fn, self.model, self.data, self.site_id,
            dummy, self.force_arrays, self.radial, self.center, self.tool_point, dummy,
            dummy, self.params, 0.0, 0.0, 0.0, controller.belief_filter is not None,
            np.zeros(3), self.out,
        ]  # fmt: skip

    def __call__(
        self, k: int, phase: float, q: np.ndarray, effort: np.ndarray, nominal: np.ndarray,
        s: float, since: float,
    ) -> int:  # fmt: skip
        """:func:`correction` at time-table row ``k``; the result in :attr:`out`."""
        args = self._args
        args[0], args[1], args[2], args[8], args[13] = (
            effort, self.intercepts[k], self.weights[k], q, nominal
        )  # fmt: skip
        args[14] = self.center if self.radial else self.schedule.local_direction(phase)
        args[16], args[17], args[18] = s, since, phase
        return int(correction(*args))


def fast_path(controller: Any) -> FastCorrection | None:
    """The fast path of an :class:`~edgecut.control.UncertaintyFeedback`, or ``None``.

    ``None`` (the Python path every tick) unless the controller has no workspace box, a
    world-frame schedule whose direction is the base class's or :class:`RadialSchedule`'s
    (not a subclass's own), a :class:`~edgecut.medium.MediumClassifier` (fitted or loaded,
    its ``proba_one`` not overridden) with a folded logistic table on raw efforts, and either
    no force estimate in use or the compiled one of
    :func:`~edgecut.control.jacobian_force_estimate` on an arm that does not carry its
    weight.
    """
    fold = getattr(controller.classifier, "folded_table", None)
    if controller.boxed or fold is None or fold[3]:
        return None
    schedule, classifier = controller.schedule, controller.classifier
    # The kernel computes what these two ``direction`` methods give; a subclass's own may not.
    if isinstance(schedule, RadialSchedule):
        known = type(schedule).direction is RadialSchedule.direction
    else:
        known = type(schedule).direction is GainSchedule.direction and not schedule.needs_pose
    if schedule.frame != "world" or not known:
        return None
    if type(classifier).proba_one is not MediumClassifier.proba_one:
        return None
    uses_force = controller.force_limit is not None or controller.contact_gain > 0.0
    force_args = getattr(controller.force_estimate, "kernel_args", None)
    if uses_force and force_args is None:
        return None
    return FastCorrection(controller, force_args if uses_force else None)
