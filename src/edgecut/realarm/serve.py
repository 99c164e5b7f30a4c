"""The embedded simulator served as a ROS 2 arm over Zenoh (``edgecut serve-sim``).

:func:`open_sim_server` builds the simulator of a robot file and a scenario and opens its
:class:`SimServer`; :meth:`SimServer.serve` serves it. It reads the same robot file as
``edgecut run --robot`` and plays the arm: it publishes
``sensor_msgs/msg/JointState`` (positions, velocities and efforts) on
``[topics] joint_states`` and takes targets on ``[topics] command``, at the control rate.
The arm is the embedded simulator's PR2 cutting a fruit (``[arm] model = "pr2"``), or any
other arm of the robot file (``"urdf"``) alone in the air (:class:`~edgecut.sim.air.AirArm`:
the dry run, with no fruit and no outcome but ``unknown``).

* ``stepped`` time (``[control] time``): one control period per target received; each tick
  publishes, in this order, serve-sim's tick (``<sim>/tick``: the ground truth and, once
  decided, the outcome, as ``std_msgs/msg/String`` JSON), the joint state stamped with the
  simulated time, and ``/clock`` (``rosgraph_msgs/msg/Clock``), which closes the tick. A
  trial over the bridge is then the in-process trial of the same seed, tick for tick.
* ``wall`` time: the simulator steps on the wall clock toward the last target received
  and stamps its states with the wall clock, like a real arm.

``<sim>/request`` / ``<sim>/reply`` carry ``reset`` (with the trial seed, the trial's
faults and, in a fruit session, its ``segment``: ``[fruit_seed, k]``, segment ``k`` of that
fruit), ``finish`` (with the goal pose: the outcome) and ``abort``. Faults
(:mod:`edgecut.realarm.faults`) are injected into the joint states for the fault tests and
for trying the safety rules (docs/real-arm.md).

Example::

    server = open_sim_server(load_robot_file("configs/robots/sim.toml"), Scenario.default(),
                             time_mode="stepped", trials=1)
    summary = server.serve()  # until one trial has ended (or server.stop() from a thread)
"""

from __future__ import annotations

import json
import signal
import threading
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from edgecut.exceptions import ConfigError, InvalidValueError
from edgecut.realarm.faults import Fault, FaultPlan, parse_fault
from edgecut.ros2.cdr import (
    CLOCK,
    JOINT_STATE,
    STRING,
    MalformedMessage,
    decode_command,
    decode_string,
    encode_clock,
    encode_joint_state,
    encode_string,
)
from edgecut.ros2.file import RobotFile
from edgecut.ros2.transport import ZenohTransport, check_endpoint

__all__ = ["SimServer", "open_sim_server"]


class SimServer:
    """The simulator as a ROS 2 arm (see the module docstring).

    Args:
        robot: The robot file.
        env: The simulator: a :class:`~edgecut.sim.CuttingEnv` (``[arm] model = "pr2"``),
            or an :class:`~edgecut.sim.air.AirArm` (any other arm, in the air).
        listen: Endpoints to listen on.
        faults: Faults injected into every trial's joint states.
        trials: Stop after this many trials have ended (finish or abort); ``None`` serves
            until interrupted.
        log: One line per event.
    """

    def __init__(
        self,
        robot: RobotFile,
        env: Any,
        *,
        listen: list[str],
        faults: list[Fault] | None = None,
        trials: int | None = None,
        log: Callable[[str], None] = lambda _msg: None,
    ) -> None:
        self.robot, self.env, self.log = robot, env, log
        self.stepped = robot.control.time == "stepped"
        self.names = robot.joint_names(env.arm)
        if tuple(self.names) != tuple(env.arm.joint_names):
            raise ConfigError(
                f"{robot.where()}: serve-sim plays the arm of [arm]; its joints must be "
                f"{list(env.arm.joint_names)} (or left out); got {list(self.names)}"
            )
        topics = robot.topics
        if not topics.sim:
            raise ConfigError(f"{robot.where()}: serve-sim needs [topics] sim, e.g. '/edgecut/sim'")
        self.base_faults = list(faults or [])
        self.faults = FaultPlan(self.base_faults)
        self.trials = trials
        self.endpoints = list(listen)
        self.tr = ZenohTransport(
            robot.transport, listen=listen, connect=[], node="edgecut_serve_sim"
        )
        self.tr.subscribe(topics.command, topics.command_type, "command")
        self.tr.subscribe(f"{topics.sim}/request", STRING, "request")
        self.pub_state = self.tr.publisher(topics.joint_states, JOINT_STATE)
        self.pub_clock = self.tr.publisher(topics.clock, CLOCK)
        self.pub_reply = self.tr.publisher(f"{topics.sim}/reply", STRING)
        self.pub_tick = self.tr.publisher(f"{topics.sim}/tick", STRING)
        self.ended = 0
        self.commands: list[int] = []  # targets received per trial
        self.late_commands = 0  # targets received after a trial's publisher stopped
        self.replies: dict[str, bytes] = {}
        self.active = False
        self.tick = 0
        self.target: np.ndarray | None = None
        self._stop = False

    # ------------------------------------------------------------------ the loop
    def serve(self) -> dict[str, Any]:
        """Serve until ``trials`` have ended, :meth:`stop`, or SIGINT / SIGTERM; close.

        SIGTERM is caught only when called on the main thread. Returns a summary:
        ``{"trials": ended, "commands": [targets received per trial], "late_commands": n}``.
        """
        main = threading.current_thread() is threading.main_thread()
        old = signal.signal(signal.SIGTERM, lambda *_: self.stop()) if main else None
        try:
            next_tick = time.monotonic()
            while not self._stop and (self.trials is None or self.ended < self.trials):
                if self.stepped:
                    got = self.tr.get(0.2)
                    if got is not None:
                        self._handle(got)
                    continue
                while (got := self.tr.get(max(0.0, next_tick - time.monotonic()))) is not None:
                    self._handle(got)
                next_tick = max(next_tick + self.robot.control_dt, time.monotonic())
                if self.active:
                    self._advance(self.target)
        except KeyboardInterrupt:
            pass
        finally:
            if main:
                signal.signal(signal.SIGTERM, old)
            self.tr.close()
        return {
            "trials": self.ended,
            "commands": self.commands,
            "late_commands": self.late_commands,
        }

    def stop(self) -> None:
        """Ask :meth:`serve` to return (from another thread or a signal handler)."""
        self._stop = True

    def _handle(self, got: Any) -> None:
        if got.tag == "request":
            self._on_request(got.payload)
        elif got.tag == "command":
            try:
                q = decode_command(self.robot.topics.command_type, got.payload, tuple(self.names))
            except MalformedMessage as exc:
                self.log(f"refused a command: {exc}")
                return
            if not self.commands:
                self.log("a command before any reset: ignored")
                return
            self.commands[-1] += 1
            if self.faults.stopped:
                self.late_commands += 1
            if self.stepped:
                if self.active:
                    self._advance(q)
            else:
                self.target = q

    def _on_request(self, payload: bytes) -> None:
        try:
            req = json.loads(decode_string(payload))
            rid, op = str(req["id"]), str(req["op"])
        except (MalformedMessage, ValueError, KeyError, TypeError) as exc:
            self.log(f"refused a request: {exc}")
            return
        if rid in self.replies:  # a retry: the same answer, nothing done twice
            self.pub_reply.put(self.replies[rid])
            return
        from edgecut.robot import Pose

        reply: dict[str, Any] = {"id": rid, "op": op}
        if op == "reset":
            seed = req.get("seed")
            try:
                extra = [parse_fault(str(f)) for f in req.get("faults", [])]
                segment = _segment(req.get("segment"), self.env)
            except InvalidValueError as exc:
                self.log(f"refused a reset: {exc}")
                return
            session = {} if segment is None else {"segment": segment}
            state = self.env.reset(seed=seed, **session)
            self.faults = FaultPlan(self.base_faults + extra)
            self.commands.append(0)
            self.tick, self.active, self.target = 0, True, np.array(state.q)
            self.log(f"trial seed {self.env.seed}: reset")
            self._publish(state)
        elif op == "status":
            reply["commands"] = self.commands[-1] if self.commands else 0
            reply["trials"] = self.ended
            self.pub_reply.put(encode_string(json.dumps(reply)))
            return
        elif op in ("finish", "abort"):
            if op == "finish":
                outcome = self.env.finish(
                    Pose.from_array(np.asarray(req["goal"], dtype=np.float64))
                )
            else:
                outcome = self.env.abort(str(req.get("reason", "aborted")))
            reply["outcome"] = _outcome(outcome)
            self.ended += self.active
            self.active = False
            self.log(f"trial seed {self.env.seed}: {outcome.kind}: {outcome.reason}")
        else:
            self.log(f"refused a request: unknown op {op!r}")
            return
        text = encode_string(json.dumps(reply))
        self.replies[rid] = text
        self.pub_reply.put(text)

    def _advance(self, q: np.ndarray | None) -> None:
        if q is None:
            return
        state = self.env.step(q)
        self.tick += 1
        self._publish(state)
        if self.env.terminated and self.active:  # the trial ended here: no finish follows
            self.active = False
            self.ended += 1
            self.log(
                f"trial seed {self.env.seed}: {self.env.outcome.kind}: {self.env.outcome.reason}"
            )

    def _publish(self, state: Any) -> None:
        env = self.env
        stamp = float(state.t) if self.stepped else time.time()
        stamp_ns = int(round(stamp * 1e9))
        stamp = stamp_ns * 1e-9
        truth = env.truth
        info = {
            "stamp_ns": stamp_ns,
            "t": float(state.t),
            "tick": self.tick,
            "truth": None
            if truth is None
            else {
                "medium": truth.medium,
                "peel_depth": float(truth.peel_depth),
                "pulp_margin": float(truth.pulp_margin),
                "max_force": float(truth.max_force),
                "force": [float(v) for v in truth.force],
                "edge": [float(v) for v in truth.edge_position],
            },
            "outcome": None if env.outcome is None else _outcome(env.outcome),
            "terminated": bool(env.terminated),
        }
        payload = encode_joint_state(stamp, self.names, state.q, state.dq, state.effort)
        routed = self.faults.route(self.tick, payload) if self.tick > 0 else [payload]
        if self.faults.stopped:
            return
        self.pub_tick.put(encode_string(json.dumps(info)))
        for p in routed:
            self.pub_state.put(p)
        if self.stepped:
            self.pub_clock.put(encode_clock(stamp))


def _segment(value: Any, env: Any) -> tuple[int, int] | None:
    """A reset's ``segment`` (``[fruit_seed, k]``) checked, or ``None``.

    ``None`` too for an arm in the air: it has no fruit to cut a segment of, and the dry
    run of a fruit session ignores it.
    """
    if value is None:
        return None
    ok = (
        isinstance(value, list)
        and len(value) == 2
        and all(isinstance(v, int) and not isinstance(v, bool) and v >= 0 for v in value)
    )
    if not ok:
        raise InvalidValueError(
            f"segment must be [fruit_seed, segment index], two non-negative ints; got {value!r}"
        )
    from edgecut.sim import AirArm

    return None if isinstance(env, AirArm) else (int(value[0]), int(value[1]))


def _outcome(outcome: Any) -> dict[str, Any]:
    return {"kind": outcome.kind, "time": float(outcome.time), "reason": outcome.reason}


def open_sim_server(
    robot: RobotFile,
    scenario: Any,
    *,
    listen: str | None = None,
    time_mode: str | None = None,
    faults: list[Fault] | None = None,
    trials: int | None = None,
    log: Callable[[str], None] = lambda _msg: None,
) -> SimServer:
    """The simulator of ``robot`` and ``scenario``, compiled, served (not yet serving).

    The PR2 cutting a fruit (:class:`~edgecut.sim.CuttingEnv`) for ``[arm] model =
    "pr2"``; any other arm alone in the air (:class:`~edgecut.sim.air.AirArm`). One
    trial is stepped before the server opens, so the kernels are compiled when it answers.

    Args:
        robot: The robot file (its ``[topics] sim`` is required).
        scenario: The scenario; its control period must be the robot file's.
        listen: The endpoint to listen on; ``None``: ``[transport] listen``'s first, else
            ``connect``'s.
        time_mode: ``"wall"`` or ``"stepped"`` instead of the robot file's ``[control] time``.
        faults: Injected into every trial's joint states (:func:`parse_fault`).
        trials: :meth:`SimServer.serve` returns after this many trials; ``None``: never.
        log: One line per event.

    Raises:
        InvalidValueError: If ``time_mode`` is neither ``"wall"`` nor ``"stepped"``.
        ConfigError: If the endpoint is not ``proto/host:port``, the rates differ, the arm
            cannot be built or ``[topics] sim`` is missing.
        TransportError: If the Zenoh session cannot listen there.
    """
    from edgecut.sim import AirArm, CuttingEnv

    if time_mode is not None:
        if time_mode not in ("wall", "stepped"):
            raise InvalidValueError(f"time_mode must be 'wall' or 'stepped'; got {time_mode!r}")
        control = robot.control.model_copy(update={"time": time_mode})
        robot = robot.model_copy(update={"control": control})
    endpoints = [listen] if listen else robot.transport.listen or robot.transport.connect
    if not endpoints:
        raise ConfigError(f"{robot.where()}: give --listen or [transport] connect")
    endpoint = check_endpoint(endpoints[0], "the endpoint to listen on")
    if abs(scenario.physics.control_dt - robot.control_dt) > 1e-12:
        raise ConfigError(
            f"{robot.where()}: [control] rate {robot.control.rate:g} Hz must match the scenario's "
            f"physics.control_dt ({1.0 / scenario.physics.control_dt:g} Hz)"
        )
    if robot.arm.model == "pr2":
        env: Any = CuttingEnv(scenario)
    else:  # an arm that is not the simulator's PR2: in the air, no fruit
        env = AirArm(robot.build_arm(), robot.control_dt)
    state = env.reset(seed=0)
    env.step(state.q)  # compile before answering
    return SimServer(robot, env, listen=[endpoint], faults=faults, trials=trials, log=log)
