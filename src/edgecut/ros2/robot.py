"""A ROS 2 arm as a :class:`~edgecut.robot.Robot`: joint states in, joint targets out.

:class:`Ros2Robot` subscribes to ``sensor_msgs/msg/JointState`` (positions, velocities,
efforts and their stamps) and publishes one joint target per control period, over the
Zenoh transport of :mod:`edgecut.ros2.transport`; the robot file
(:mod:`edgecut.ros2.file`) says where and how. :func:`edgecut.trial.run_trial`
drives it tick by tick like the simulator.

Safety on the robot side (docs/real-arm.md, "Safety"): a state is taken only if *fresh*
(its stamp newer than the last one taken, its age ``now - stamp`` at most
``max_state_age``, ``now`` the wall clock or in stepped time the last ``/clock``; not a
duplicate, out of order or malformed). A tick without one is a *bad tick*: ``step``
returns the last fresh state, stamp unchanged, so a controller sees stale data as stale
and never computes a correction from it; ``max_bad_ticks`` in a row, or a silent arm
(``silence_timeout``), abort the trial, after which nothing is sent and the controller
holds the last target, a safe one (every target is clipped to the joint limits and to
``velocity / rate`` from the last). Refusals, bad ticks and the abort are
:attr:`Ros2Robot.events`. With ``[topics] sim`` (``edgecut serve-sim``) the outcome and
ground truth are the simulator's; a real arm's trials end ``unknown`` or ``aborted``.
"""

from __future__ import annotations

import json
import math
import os
import time
from collections.abc import Callable
from typing import Any

import numpy as np
import numpy.typing as npt

from edgecut._validation import as_array
from edgecut.exceptions import ConfigError, InvalidValueError, ShapeError, StateError
from edgecut.robot.arm import ArmModel
from edgecut.robot.base import RobotState
from edgecut.ros2.cdr import (
    CLOCK,
    JOINT_STATE,
    STRING,
    MalformedMessage,
    decode_clock,
    decode_joint_state,
    encode_command,
    encode_string,
)
from edgecut.ros2.file import RobotFile
from edgecut.ros2.transport import Received, ZenohTransport
from edgecut.ros2.types import (
    CONNECT_TIMEOUT,
    UNKNOWN_OUTCOME,
    ArmOutcome,
    ArmTruth,
    RobotUnreachable,
    Tick,
    json_of,
    outcome_of,
)

__all__ = ["ArmOutcome", "ArmTruth", "RobotUnreachable", "Ros2Robot", "UNKNOWN_OUTCOME"]


class Ros2Robot:
    """A ROS 2 arm over Zenoh (see the module docstring).

    Args:
        robot: The robot file.
        transport: An open transport (a fault-injecting one in tests); ``None`` opens
            the robot file's.
        clock: The wall clock ages are measured against [s, the stamps' epoch];
            ``time.time`` by default.

    Attributes:
        arm: The arm model of ``[arm]``.
        control_dt: The control period [s].
        joint_names: The joints of the targets and of every :class:`RobotState`.
        events: This trial's refusals, bad ticks and abort (dicts with ``t``, ``what``).
        outcome: The trial's outcome once known (an :class:`ArmOutcome`).
        sim_faults: serve-sim faults (``"drop@20"``, see ``edgecut serve-sim --fault``)
            sent with each reset; ``[]``. For trying the safety rules without hardware.
        truth: serve-sim's ground truth of the last state, else ``None``.
        clipped_targets: Targets the limits changed this trial.
        sent: Targets sent this trial.
    """

    def __init__(
        self,
        robot: RobotFile,
        *,
        transport: ZenohTransport | None = None,
        clock: Callable[[], float] = time.time,
    ) -> None:
        self.file = robot
        self.arm: ArmModel = robot.build_arm()
        self.control_dt = robot.control_dt
        self.joint_names = robot.joint_names(self.arm)
        self._lower, self._upper, self._velocity = robot.limits(self.arm)
        self._clock = clock
        self._stepped = robot.control.time == "stepped"
        self._transport = ZenohTransport(robot.transport) if transport is None else transport
        tr, topics = self._transport, robot.topics
        self._command = tr.publisher(topics.command, topics.command_type)
        tr.subscribe(topics.joint_states, JOINT_STATE, "state")
        if self._stepped:
            tr.subscribe(topics.clock, CLOCK, "clock")
        self._sim = bool(topics.sim)
        if self._sim:
            self._request_pub = tr.publisher(f"{topics.sim}/request", STRING)
            tr.subscribe(f"{topics.sim}/reply", STRING, "reply")
            tr.subscribe(f"{topics.sim}/tick", STRING, "tick")
        self._index: dict[tuple[str, ...], list[int]] = {}
        self._request_id = 0
        self._client = os.urandom(8).hex()
        self.sim_faults: list[str] = []
        self._pending: list[Received] = []
        self._state: RobotState | None = None
        self._reset_fields()

    def _reset_fields(self) -> None:
        self.events: list[dict[str, Any]] = []
        self.outcome: ArmOutcome | None = None
        self.truth: ArmTruth | None = None
        self.clipped_targets = 0
        self.sent = 0
        self._halted = False
        self._sim_terminated = False
        self._bad_run = 0
        self._last_stamp = -math.inf
        self._stamp = 0
        self._t0 = 0.0
        self._ticks: dict[int, dict[str, Any]] = {}
        self._last_arrival = time.monotonic()
        self._clock_now = -math.inf

    # ------------------------------------------------------------------ Robot protocol
    def reset(
        self, *, seed: int | None = None, segment: tuple[int, int] | None = None
    ) -> RobotState:
        """Start a trial at the arm's current pose (serve-sim: the trial of ``seed``).

        ``segment``: ``(fruit_seed, k)`` in a fruit session, segment ``k`` of the fruit of
        ``fruit_seed``: serve-sim cuts that segment of that fruit (the simulator's
        ``reset(seed=..., segment=...)``); a real arm's person has placed it.

        Raises:
            RobotUnreachable: If no controller subscribes to the command topic, serve-sim
                does not answer, or no fresh joint state comes within 15 s.
            ConfigError: If a joint of ``[arm] joints`` is not in the joint states.
        """
        self._reset_fields()
        self._pending.clear()
        while self._transport.get(0.0) is not None:  # what came before this trial
            pass
        self._wait_matched(self._command, "command", self.file.topics.command)
        if self._sim:
            self._wait_matched(
                self._request_pub, "serve-sim request", f"{self.file.topics.sim}/request"
            )
            faults = list(self.sim_faults)
            session = {} if segment is None else {"segment": [int(segment[0]), int(segment[1])]}
            self._request(
                "reset", seed=None if seed is None else int(seed), faults=faults, **session
            )
        deadline = time.monotonic() + CONNECT_TIMEOUT
        tick = self._collect(deadline, first=True)
        if tick.fresh is None:
            raise RobotUnreachable(
                f"{self.file.where()}: no fresh JointState on {self.file.topics.joint_states!r} "
                f"within {CONNECT_TIMEOUT:.0f} s ({'; '.join(tick.why) or 'nothing came'}); is "
                "the arm publishing and the bridge running?"
            )
        msg = tick.fresh
        self._t0 = 0.0 if self._sim else msg.stamp
        state = self._accept(msg)
        self._last_target = np.clip(state.q, self._lower, self._upper)
        self._next_tick = time.monotonic()
        self.events.append(
            {
                "t": float(state.t),
                "what": "robot",
                "name": self.file.name,
                "effort": self.file.control.effort,
                "time": self.file.control.time,
                "transport": self.file.transport.format,
            }
        )
        return state

    def step(self, q_target: npt.ArrayLike) -> RobotState:
        """Send one target (clipped to the limits), wait one period, return the fresh state.

        After an abort nothing is sent and the last state is returned. A bad tick returns
        the last fresh state unchanged (same stamp).

        Raises:
            StateError: Before :meth:`reset`.
            ShapeError: If ``q_target`` is not one value per joint.
            InvalidValueError: If it holds NaN or Inf (nothing is sent).
        """
        if self._state is None:
            raise StateError("step() called before reset(); call reset(seed=...) first")
        if self._halted:
            return self._state
        n = len(self.joint_names)
        target = as_array(q_target, "q_target")
        if target.shape != (n,):
            raise ShapeError(
                f"q_target must have shape ({n},), one per joint; got shape {target.shape}"
            )
        if not np.all(np.isfinite(target)):
            raise InvalidValueError(
                f"q_target must be finite; got {target.tolist()} (nothing sent)"
            )
        step = self._velocity * self.control_dt
        safe = np.clip(
            np.clip(target, self._last_target - step, self._last_target + step),
            self._lower,
            self._upper,
        )
        if float(np.max(np.abs(safe - target))) > 1e-9:
            self.clipped_targets += 1
        self._command.put(
            encode_command(self.file.topics.command_type, self.joint_names, safe, self.control_dt)
        )
        self._last_target = safe
        self.sent += 1
        if self._stepped:
            tick = self._collect(time.monotonic() + self.file.safety.silence_timeout)
        else:
            self._next_tick = max(self._next_tick + self.control_dt, time.monotonic())
            tick = self._collect(self._next_tick)
        if tick.fresh is not None:
            self._bad_run = 0
            return self._accept(tick.fresh)
        if self._halted:  # silent
            return self._state
        self._bad_run += 1
        why = "; ".join(tick.why) or "no joint state this tick"
        self.events.append(
            {"t": float(self._state.t), "what": "bad_tick", "tick": self.sent, "why": why}
        )
        limit = self.file.safety.max_bad_ticks
        if self._bad_run >= limit:
            self._halt(
                f"robot: {self._bad_run} bad ticks in a row (max_bad_ticks = {limit}); last: {why}"
            )
        return self._state

    # ------------------------------------------------------------------ outcome
    def finish(self, goal: Any) -> ArmOutcome:
        """The trial's outcome: serve-sim's, else ``unknown`` (a real arm has no ground truth)."""
        if self.outcome is not None:
            return self.outcome
        t = float(self._state.t) if self._state is not None else 0.0
        if self._sim:
            pose = np.asarray(
                goal.as_array() if hasattr(goal, "as_array") else goal, dtype=np.float64
            )
            reply = self._request("finish", goal=pose.tolist())
            self.outcome = outcome_of(reply) or ArmOutcome(
                UNKNOWN_OUTCOME, t, "serve-sim gave no outcome"
            )
        else:
            self.outcome = ArmOutcome(
                UNKNOWN_OUTCOME,
                t,
                "a real arm reports no outcome: label the trial (success, stuck_in_peel, "
                "segment_torn) from what you saw",
            )
        return self.outcome

    def abort(self, reason: str) -> ArmOutcome:
        """End the trial for the loop's reason; nothing more is sent."""
        if self.outcome is None:
            t = float(self._state.t) if self._state is not None else 0.0
            sim = outcome_of(self._request("abort", reason=reason)) if self._sim else None
            self.outcome = sim or ArmOutcome("aborted", t, reason)
        self._halted = True
        return self.outcome

    @property
    def terminated(self) -> bool:
        """Whether the trial has ended early (a safety abort, or serve-sim's failure)."""
        return self._halted or self._sim_terminated

    def sim_status(self) -> dict[str, Any]:
        """serve-sim's count of this trial's targets received (``{"commands": n}``)."""
        if not self._sim:
            raise StateError(f"{self.file.where()} has no [topics] sim: a real arm has no status")
        return self._request("status")

    @property
    def has_ground_truth(self) -> bool:
        """Whether outcomes come from a simulator (serve-sim) rather than a person."""
        return self._sim

    def close(self) -> None:
        """Close the transport."""
        self._transport.close()

    # ------------------------------------------------------------------ internals
    def _halt(self, reason: str) -> None:
        t = float(self._state.t) if self._state is not None else 0.0
        self._halted = True
        if self.outcome is None:
            self.outcome = ArmOutcome("aborted", t, reason)
        self.events.append({"t": t, "what": "abort", "reason": reason})

    def _wait_matched(self, pub: Any, what: str, topic: str) -> None:
        zpub: Any = pub
        if getattr(zpub, "matching_status", None) is None:
            return  # a transport without matching status (a test double)
        deadline = time.monotonic() + CONNECT_TIMEOUT
        where = self.file.transport.connect or self.file.transport.listen
        while not zpub.matching_status.matching:
            if time.monotonic() > deadline:
                raise RobotUnreachable(
                    f"{self.file.where()}: nothing subscribes to the {what} topic {topic!r} "
                    f"after {CONNECT_TIMEOUT:.0f} s; is the controller (or edgecut serve-sim) "
                    f"running and reachable at {where}?"
                )
            time.sleep(0.01)

    def _request(self, op: str, **kw: Any) -> dict[str, Any]:
        self._request_id += 1
        rid = f"{self._client}-{self._request_id}"  # unique across clients and restarts
        text = json.dumps({"id": rid, "op": op, **kw})
        deadline = time.monotonic() + CONNECT_TIMEOUT
        resend = 0.0
        while time.monotonic() < deadline:
            if time.monotonic() >= resend:
                self._request_pub.put(encode_string(text))
                resend = time.monotonic() + 0.5
            got = self._transport.get(0.05)
            if got is None:
                continue
            if got.tag == "reply":
                reply = json_of(got.payload)
                if reply is not None and reply.get("id") == rid:
                    return reply
            else:
                self._pending.append(got)
        raise RobotUnreachable(
            f"{self.file.where()}: serve-sim did not answer {op!r} in {CONNECT_TIMEOUT:.0f} s"
        )

    def _next(self, deadline: float) -> Received | None:
        if self._pending:
            return self._pending.pop(0)
        return self._transport.get(max(0.0, deadline - time.monotonic()))

    def _collect(self, deadline: float, *, first: bool = False) -> Tick:
        """Read messages until the tick ends; keep the newest fresh state.

        Wall time: the tick ends at ``deadline`` (the period's end), or at the first fresh
        state when ``first``. Stepped time: the tick ends with its ``/clock`` message
        (serve-sim sends a tick's state before its clock, on one link, in order), or with
        the first clock after a fresh state when ``first``. Past ``deadline`` with nothing
        (stepped), or with no state for ``silence_timeout`` (wall), the arm is silent.
        """
        tick = Tick()
        silence = self.file.safety.silence_timeout
        while True:
            if (
                not self._stepped
                and tick.fresh is not None
                and (first or time.monotonic() >= deadline)
            ):
                return tick
            got = self._next(deadline)
            if got is None:
                if first:
                    return tick
                if not self._stepped and time.monotonic() - self._last_arrival <= silence:
                    return tick  # the period is over without a fresh state: a bad tick
                what = "joint state or clock" if self._stepped else "joint state"
                self._halt(
                    f"robot: the arm is silent: no {what} for {silence:g} s (silence_timeout)"
                )
                return tick
            if got.tag == "state":
                self._last_arrival = got.arrival
                self._judge(got, tick, first)
            elif got.tag == "tick":
                info = json_of(got.payload)
                if info is not None and isinstance(info.get("stamp_ns"), int):
                    self._ticks[info["stamp_ns"]] = info
                    self._sim_outcome(info)  # the sim's verdict stands whatever the states do
            elif got.tag == "clock" and self._stepped:
                try:
                    self._clock_now = max(self._clock_now, decode_clock(got.payload))
                except MalformedMessage:
                    tick.why.append("a malformed clock message")
                    continue
                if tick.fresh is not None or not first:
                    self._recheck_age(tick, first)
                    return tick

    def _judge(self, got: Received, tick: Tick, first: bool) -> None:
        try:
            msg = decode_joint_state(got.payload)
        except MalformedMessage as exc:
            tick.why.append(f"malformed joint state ({exc})")
            self.events.append({"t": self._t_now(), "what": "malformed_state", "error": str(exc)})
            return
        order = self._order(msg.names)
        if order is None:
            tick.why.append("a joint state without the arm's joints")
            return
        if len(msg.velocity) == 0 or len(msg.effort) == 0:
            tick.why.append("a joint state without velocities or efforts")
            self.events.append({"t": self._t_now(), "what": "incomplete_state", "stamp": msg.stamp})
            return
        seen = msg.stamp == self._last_stamp or (
            tick.fresh is not None and msg.stamp == tick.fresh.stamp
        )
        if seen or msg.stamp < self._last_stamp:
            what = "duplicate_state" if seen else "out_of_order_state"
            tick.why.append(f"{what.replace('_', ' ')} (stamp {msg.stamp:.9f} s)")
            self.events.append({"t": self._t_now(), "what": what, "stamp": msg.stamp})
            return
        if not self._stepped and self._stale(msg.stamp, self._clock(), tick):
            return
        if tick.fresh is not None and msg.stamp < tick.fresh.stamp:  # after a newer one
            tick.why.append(f"out of order state (stamp {msg.stamp:.9f} s)")
            self.events.append(
                {"t": self._t_now(), "what": "out_of_order_state", "stamp": msg.stamp}
            )
            return
        tick.fresh = msg

    def _recheck_age(self, tick: Tick, first: bool) -> None:
        """Stepped time: the age of the tick's state against the tick's clock."""
        if (
            tick.fresh is not None
            and not first
            and self._stale(tick.fresh.stamp, self._clock_now, tick)
        ):
            tick.fresh = None

    def _stale(self, stamp: float, now: float, tick: Tick) -> bool:
        age = now - stamp
        limit = self.file.safety.max_state_age
        if age <= limit:
            return False
        tick.why.append(f"a state {age:.3f} s old (max_state_age {limit:g} s)")
        self.events.append({"t": self._t_now(), "what": "stale_state", "stamp": stamp, "age": age})
        return True

    def _sim_outcome(self, info: dict[str, Any]) -> None:
        out = info.get("outcome")
        if isinstance(out, dict) and self.outcome is None:
            self.outcome = ArmOutcome(str(out["kind"]), float(out["time"]), str(out["reason"]))
        self._sim_terminated = self._sim_terminated or bool(info.get("terminated", False))

    def _t_now(self) -> float:
        return float(self._state.t) if self._state is not None else 0.0

    def _order(self, names: tuple[str, ...]) -> list[int] | None:
        idx = self._index.get(names)
        if idx is None:
            missing = [j for j in self.joint_names if j not in names]
            if missing:
                if self._state is None:
                    raise ConfigError(
                        f"{self.file.where()}: [arm] joints {missing} are not in the JointState "
                        f"on {self.file.topics.joint_states!r}, which names {list(names)}"
                    )
                return None
            idx = self._index[names] = [names.index(j) for j in self.joint_names]
        return idx

    def _accept(self, msg: Any) -> RobotState:
        idx = self._order(msg.names)
        assert idx is not None
        self._last_stamp = msg.stamp
        key = int(round(msg.stamp * 1e9))
        info = self._ticks.pop(key, None)
        self._ticks = {k: v for k, v in self._ticks.items() if k > key}
        t = msg.stamp - self._t0
        if info is not None:
            t = float(info["t"])
            truth = info.get("truth")
            if isinstance(truth, dict):
                self.truth = ArmTruth(
                    str(truth["medium"]),
                    float(truth["peel_depth"]),
                    float(truth["pulp_margin"]),
                    float(truth["max_force"]),
                    np.asarray(truth["force"], dtype=np.float64),
                    np.asarray(truth["edge"], dtype=np.float64),
                )
        q = msg.position[idx].copy()
        state = RobotState(
            t, q, msg.velocity[idx].copy(), msg.effort[idx].copy(), self.arm.fk(q), self._stamp
        )
        self._stamp += 1
        self._state = state
        return state
