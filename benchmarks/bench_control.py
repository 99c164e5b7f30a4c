"""Time one full control tick (belief, correction, one IK step) against mink's IK step alone.

One tick of the closed loop as :func:`edgecut.trial.run_trial` runs it at 1 kHz:
``UncertaintyFeedback.correct`` (the classifier's logistic model on the efforts, the
paper's two-phase schedule, the clamps: its compiled tick, :mod:`edgecut.control.compiled`;
the servo's belief filter and integral law run in Python after it), the corrected pose as a
(7,) array, and one ``ArmModel.ik_step`` toward it with joint and velocity limits. The peer
is mink's IK step on the same arm (``solve_ik`` with a frame task, a posture task and the
same limits, daqp), in the same run. The classifier is a real ``MediumClassifier`` fitted
to synthetic efforts (its cost does not depend on the data).

The same full tick with the improved controller's ingredients on (``servo``: the
integral law with its set point, the log-odds belief filter) is timed beside it, and so
is the tick of ``paper-contact`` (the paper's law on the contact-aware belief: the force on
the tool estimated from the efforts through the arm's Jacobian at every tick), and the tick
of ``paper-contact-radial`` (the contact-aware belief and the correction along the edge's
direction to the fruit's centre), and the tick of ``robust``, the improved controller (the
same belief and direction, the asymmetric PI law with its entry and end-of-path limits), as
``make_controller`` builds it, and the ticks of ``memory`` and ``probe`` around it.

Prints medians, p95 and p99 [µs] and the ratio. Goal: the full tick under 50 µs median and
200 µs p99 (a fifth of a 1 kHz period).

Usage:
    python benchmarks/bench_control.py [--ticks 5000]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from _peers import mink_ik_step

from edgecut.control import (
    PIGains,
    RadialSchedule,
    TwoPhaseSchedule,
    UncertaintyFeedback,
    controller_spec,
    jacobian_force_estimate,
)
from edgecut.control.memory import FruitMemory
from edgecut.control.probe import FlatProbe
from edgecut.medium import LogOddsFilter, MediumClassifier
from edgecut.robot import RobotState, pr2_right_arm


def stats(name: str, t: np.ndarray) -> str:
    p50, p95, p99 = np.percentile(t * 1e6, [50, 95, 99])
    return f"{name:<42} median {p50:7.1f} µs   p95 {p95:7.1f} µs   p99 {p99:7.1f} µs"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ticks", type=int, default=5000)
    ap.add_argument("--warmup", type=int, default=500)
    args = ap.parse_args()
    dt = 0.001
    rng = np.random.default_rng(0)
    arm = pr2_right_arm()
    q0 = np.array(arm.posture)
    start = arm.fk(q0)

    # A classifier fitted on synthetic efforts: two Gaussian classes over 24 time indices.
    n = 2400
    t_index = np.tile(np.arange(24), n // 24)
    y = np.where(rng.random(n) < 0.5, "peel", "pulp")
    efforts = rng.normal(0.0, 1.0, (n, 7)) + (y == "peel")[:, None] * 0.8
    clf = MediumClassifier().fit(np.column_stack([efforts, t_index]), y)
    ctl = UncertaintyFeedback(clf, TwoPhaseSchedule.paper([0.0, 1.0, 0.0], gain=0.01))
    servo = UncertaintyFeedback(
        clf,
        TwoPhaseSchedule.paper([0.0, 1.0, 0.0], gain=0.01),
        belief_filter=LogOddsFilter(20.0),
        law="integral",
        rate=0.005,
        setpoint=0.3,
    )
    contact = UncertaintyFeedback(
        clf,
        TwoPhaseSchedule.paper([0.0, 1.0, 0.0], gain=0.01),
        contact_gain=0.5,
        force_estimate=jacobian_force_estimate(pr2_right_arm()),  # its own model, as in a trial
    )

    def toward_centre() -> RadialSchedule:
        """The boundary normal as make_controller builds it: the centre 60 mm from the tool."""
        return RadialSchedule(
            start.position + np.array([0.0, 0.06, -0.02]),
            gain=0.01,
            tool_point=[0.06, 0.0, -0.008],
        )

    radial = UncertaintyFeedback(
        clf,
        toward_centre(),
        contact_gain=0.5,
        force_estimate=jacobian_force_estimate(pr2_right_arm()),
    )
    # The robust controller with the registry's gains (controller_spec("robust")).
    spec = controller_spec("robust")
    assert isinstance(spec.pi, PIGains) and not isinstance(spec.setpoint, str)

    def robust_law() -> UncertaintyFeedback:
        assert isinstance(spec.pi, PIGains) and not isinstance(spec.setpoint, str)
        return UncertaintyFeedback(
            clf,
            toward_centre(),
            contact_gain=spec.contact_gain,
            force_estimate=jacobian_force_estimate(pr2_right_arm()),
            law="pi",
            setpoint=float(spec.setpoint),
            pi=spec.pi,
        )

    robust = robust_law()

    # The controller with memory around a second robust, its corridor active: one segment
    # of the same ticks run and reported a success first (the clamp runs every tick).
    inner = robust_law()
    memory = FruitMemory(inner, controller_spec("memory").memory)
    # And on a fruit's first segment: no corridor yet, the offset along the normal still
    # measured at every tick past ``from_phase`` (what the belief learns from).
    first = FruitMemory(robust_law(), controller_spec("memory").memory)
    # The deliberate probe around a third robust: its touch at decision 10, read at 11, and
    # the fruit's earlier wall there remembered (one segment of the same ticks run first).
    probe = FlatProbe(
        robust_law(), jacobian_force_estimate(pr2_right_arm()), controller_spec("probe").probe
    )

    total = args.ticks + args.warmup
    radius = 0.03
    angles = np.linspace(0.0, 2 * np.pi, total)
    nominal = np.tile(start.as_array(), (total, 1))
    nominal[:, 0] += radius * (np.cos(angles) - 1.0)
    nominal[:, 2] += radius * np.sin(angles)
    efforts_t = rng.normal(0.0, 1.0, (total, 7))

    # The robot hands the loop its state; building it is the driver's cost, not the tick's.
    states = [
        RobotState(t=i * dt, q=q0, dq=np.zeros(7), effort=efforts_t[i], tool_pose=start, stamp=i)
        for i in range(total)
    ]

    def tick_with(c: UncertaintyFeedback, i: int, q: np.ndarray) -> np.ndarray:
        row = nominal[i]
        offset, _ = c.correct(i * 24 // total, i / total, states[i], row)
        commanded = row.copy()
        commanded[:3] += offset
        return arm.ik_step(q, commanded, dt=dt, posture_gain=0.0)  # a (7,) pose array

    def tick(i: int, q: np.ndarray) -> np.ndarray:
        return tick_with(ctl, i, q)

    def servo_tick(i: int, q: np.ndarray) -> np.ndarray:
        return tick_with(servo, i, q)

    def contact_tick(i: int, q: np.ndarray) -> np.ndarray:
        return tick_with(contact, i, q)

    def radial_tick(i: int, q: np.ndarray) -> np.ndarray:
        return tick_with(radial, i, q)

    def robust_tick(i: int, q: np.ndarray) -> np.ndarray:
        return tick_with(robust, i, q)

    def memory_tick_with(m: FruitMemory | FlatProbe, i: int, q: np.ndarray) -> np.ndarray:
        row = nominal[i]
        offset, _ = m.correct(i * 24 // total, i / total, states[i], row)
        commanded = row.copy()
        commanded[:3] += offset
        return arm.ik_step(q, commanded, dt=dt, posture_gain=0.0)

    def memory_tick(i: int, q: np.ndarray) -> np.ndarray:
        return memory_tick_with(memory, i, q)

    def first_tick(i: int, q: np.ndarray) -> np.ndarray:
        return memory_tick_with(first, i, q)

    def probe_tick(i: int, q: np.ndarray) -> np.ndarray:
        return memory_tick_with(probe, i, q)

    memory.begin_fruit()
    memory.reset()
    for i in range(total):
        memory.correct(i * 24 // total, i / total, states[i], nominal[i])
    memory.end_segment("success")
    assert memory.corridor(0.5)[0] > -np.inf  # the corridor is on for the timed ticks
    first.begin_fruit()
    probe.begin_fruit()
    probe.reset()
    for i in range(total):
        probe.correct(i * 24 // total, i / total, states[i], nominal[i])
    probe.end_segment("success")
    print(f"probe: the fruit's earlier walls by decision {probe.memory_state()['walls']}")

    mink_step = mink_ik_step(arm, q0, dt)

    def mink_tick(i: int, q: np.ndarray) -> np.ndarray:
        return mink_step(q, nominal[i])

    def belief_only(i: int, q: np.ndarray) -> np.ndarray:
        clf.proba_one(efforts_t[i], i * 24 // total)
        return q

    results = {}
    for name, fn in (
        ("edgecut full tick (belief+law+IK)", tick),
        ("edgecut servo tick (+filter, integral)", servo_tick),
        ("edgecut contact tick (+force estimate)", contact_tick),
        ("edgecut radial tick (+radial)", radial_tick),
        ("edgecut robust tick (+PI law)", robust_tick),
        ("edgecut memory tick (robust + corridor)", memory_tick),
        ("edgecut memory tick (first segment)", first_tick),
        ("edgecut probe tick (robust + touch, floor)", probe_tick),
        ("edgecut proba_one alone", belief_only),
        ("mink IK step alone", mink_tick),
    ):
        ctl.reset()
        servo.reset()
        contact.reset()
        radial.reset()
        robust.reset()
        memory.reset()
        first.reset()
        probe.reset()
        q = q0.copy()
        times = np.empty(args.ticks)
        for i in range(total):
            t0 = time.perf_counter()
            q = fn(i, q)
            t1 = time.perf_counter()
            if i >= args.warmup:
                times[i - args.warmup] = t1 - t0
        results[name] = times
        print(stats(name, times))
    full = results["edgecut full tick (belief+law+IK)"]
    peer = results["mink IK step alone"]
    print(
        f"ratio mink IK step / edgecut full tick: median {np.median(peer) / np.median(full):.1f}x, "
        f"p99 {np.percentile(peer, 99) / np.percentile(full, 99):.1f}x"
    )
    rob, mem = (
        results["edgecut robust tick (+PI law)"],
        results["edgecut memory tick (robust + corridor)"],
    )
    one = results["edgecut memory tick (first segment)"]
    print(f"ratio memory tick / robust tick: median {np.median(mem) / np.median(rob):.2f}x")
    print(
        f"ratio memory tick (first segment) / robust tick: median "
        f"{np.median(one) / np.median(rob):.2f}x"
    )
    pro = results["edgecut probe tick (robust + touch, floor)"]
    print(f"ratio probe tick / robust tick: median {np.median(pro) / np.median(rob):.2f}x")
    for name in (
        "edgecut full tick (belief+law+IK)",
        "edgecut servo tick (+filter, integral)",
        "edgecut contact tick (+force estimate)",
        "edgecut radial tick (+radial)",
        "edgecut robust tick (+PI law)",
        "edgecut memory tick (robust + corridor)",
        "edgecut memory tick (first segment)",
        "edgecut probe tick (robust + touch, floor)",
    ):
        t = results[name]
        ok = np.median(t) < 50e-6 and np.percentile(t, 99) < 200e-6
        print(f"goal for {name} (median < 50 µs, p99 < 200 µs): {'met' if ok else 'not met'}")


if __name__ == "__main__":
    main()
