"""The deliberate probe (edgecut.control.probe): the touch, its reading and its floor."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from _factories import toy_classifier
from hypothesis import given
from hypothesis import strategies as st

from edgecut.control import PIGains, RadialSchedule, UncertaintyFeedback, controller_spec
from edgecut.control.probe import FlatProbe, ProbeGains, wall_distance
from edgecut.exceptions import InvalidValueError
from edgecut.robot import RobotState, pr2_right_arm
from edgecut.trial import as_remembering

ARM = pr2_right_arm()
Q0 = np.array(ARM.posture)
START = ARM.fk(Q0)
CENTRE = START.position + [0.0, 0.06, -0.02]
GAINS = PIGains(
    back_gain=0.004, approach_gain=0.006, back_rate=0.02, approach_rate=0.01,
    entry_bias=0.002, entry_phase=0.1,
)  # fmt: skip


def law() -> UncertaintyFeedback:
    schedule = RadialSchedule(CENTRE, tool_point=[0.06, 0.0, -0.008])
    return UncertaintyFeedback(toy_classifier(), schedule, law="pi", setpoint=0.4, pi=GAINS)


D = RadialSchedule(CENTRE, tool_point=[0.06, 0.0, -0.008]).direction(0.0, None, START.as_array())


def state(i: int, effort: np.ndarray | None = None) -> RobotState:
    rng = np.random.default_rng(i)
    e = rng.normal(0.0, 1.5, 7) if effort is None else effort
    return RobotState(t=0.2 * i, q=Q0, dq=np.zeros(7), effort=e, tool_pose=START, stamp=i)


def wall_force(rise_at: dict[int, float]):
    """A force estimate along ``D``: ``rise_at[stamp]`` N at those stamps, 0 elsewhere."""

    def force(s: RobotState) -> np.ndarray:
        return D * rise_at.get(int(s.stamp), 0.0)

    return force


def drive(ctl: FlatProbe, n: int = 24) -> list[np.ndarray]:
    ctl.reset()
    out = []
    for i in range(n):
        offset, _ = ctl.correct(i, i / n, state(i), START.as_array())
        assert np.all(np.isfinite(offset))
        out.append(offset)
    return out


@given(st.floats(0.001, 0.008), st.floats(500.0, 5000.0), st.floats(0.0, 3.0), st.data())
def test_the_reading_inverts_the_touch_model_within_its_window(
    depth: float, k: float, f0: float, data: st.DataObject
) -> None:
    g = ProbeGains(depth=depth, stiffness=k, free_force=f0)
    distance = data.draw(st.floats(-depth, 0.0))
    assert wall_distance(f0 + k * (distance + depth), g) == pytest.approx(distance, abs=1e-9)
    assert wall_distance(f0 - 1.0, g) == -depth  # no wall within the push
    assert wall_distance(f0 + k * depth + 5.0, g) == 0.0  # pressed at or into it
    assert math.isnan(wall_distance(math.nan, g))


def test_a_touch_pushes_toward_the_peel_and_its_wall_floors_what_follows() -> None:
    g = ProbeGains(
        decisions=(5,), depth=0.004, stiffness=2000.0, free_force=0.0, margin=0.001, hold=20,
        blind=False,
    )  # fmt: skip
    # The wall 1 mm beyond the offset held at decision 5: the push winds the servo 3 mm
    # against it, 6 N at the reading (decision 6).
    ctl = FlatProbe(law(), wall_force({6: 6.0}), g)
    plain = drive(FlatProbe(law(), wall_force({}), ProbeGains(decisions=(22,))), 22)
    out = drive(ctl, 22)
    for i in range(5):
        assert np.array_equal(out[i], plain[i])  # before the touch: the wrapped law's
    held = float(out[4] @ D)
    assert float(out[5] @ D) == pytest.approx(held - 0.004)  # the touch, toward the peel
    assert ctl.walls[5] == pytest.approx(held - 0.001)
    for i in range(6, 22):
        assert float(out[i] @ D) >= held - 0.001 + 0.001 - 1e-12  # the wall plus the margin
    (touch,) = [e for e in ctl.events if e["what"] == "probe"]
    assert touch["decision"] == 5 and touch["distance"] == pytest.approx(-0.001)
    # Held for two decisions and blind: the reading holds the last offset, and the floor
    # is gone after decision 7.
    short = FlatProbe(law(), wall_force({6: 6.0}), dataclasses.replace(g, hold=2, blind=True))
    out = drive(short, 22)
    assert np.allclose(out[6], out[4], rtol=0.0, atol=1e-12)  # the reading: the offset before
    assert short.floor(7) == pytest.approx(held) and short.floor(8) == -np.inf


def test_a_push_that_meets_nothing_leaves_the_law_free() -> None:
    g = ProbeGains(decisions=(5,), free_force=0.5, margin=0.001)
    ctl = FlatProbe(law(), wall_force({}), g)
    out = drive(ctl, 12)
    assert ctl.walls[5] == pytest.approx(float(out[4] @ D) - g.depth)
    assert ctl.touches[0]["distance"] == -g.depth


def test_a_bad_force_skips_the_reading_and_never_reaches_a_command() -> None:
    def force(s: RobotState) -> np.ndarray:
        return np.full(3, np.nan) if s.stamp == 6 else np.zeros(3)

    ctl = FlatProbe(law(), force, ProbeGains(decisions=(5, 10)))
    drive(ctl, 24)  # asserts every offset finite
    assert 5 not in ctl.walls and 10 in ctl.walls
    assert math.isnan(ctl.touches[0]["force_rise"])


def test_a_fruits_walls_floor_its_next_segment_before_the_touch_and_resume() -> None:
    g = ProbeGains(
        decisions=(8,), depth=0.004, stiffness=2000.0, free_force=0.0, margin=0.002, hold=20
    )
    ctl = FlatProbe(law(), wall_force({9: 8.0}), g)  # at the wall: distance 0
    ctl.begin_fruit()
    first = drive(ctl, 24)
    ctl.end_segment("stuck_in_peel")
    wall = float(first[7] @ D)
    assert ctl.memory_state() == {"walls": {"8": [pytest.approx(wall)]}}
    resumed = FlatProbe(law(), wall_force({9: 8.0}), g)
    resumed.load_memory(ctl.memory_state())
    a, b = drive(ctl, 24), drive(resumed, 24)
    assert all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))
    assert float(a[7] @ D) >= wall + 0.002 - 1e-12  # floored from decision 7, before the touch
    ctl.begin_fruit()
    assert ctl.memory_state() == {"walls": {}}
    for bad in ({}, {"walls": []}, {"walls": {"x": [1.0]}}, {"walls": {"3": [math.inf]}}):
        with pytest.raises(InvalidValueError, match="probe memory"):
            resumed.load_memory(bad)


def test_probe_gains_refuse_bad_values_and_the_probe_is_registered() -> None:
    for kwargs in (
        {"decisions": ()}, {"decisions": (0,)}, {"decisions": (23,)}, {"decisions": (True,)},
        {"depth": 0.0}, {"stiffness": -1.0}, {"margin": -0.001}, {"remember": 1}, {"hold": -1},
        {"blind": "yes"},
    ):  # fmt: skip
        with pytest.raises(InvalidValueError):
            ProbeGains(**kwargs)
    assert ProbeGains(decisions=(9, 3, 3)).decisions == (3, 9)
    with pytest.raises(InvalidValueError, match="UncertaintyFeedback"):
        FlatProbe(object(), wall_force({}))  # type: ignore[arg-type]
    spec, robust = controller_spec("probe"), controller_spec("robust")
    assert spec.probe is not None and spec.pi == robust.pi and spec.mode == robust.mode
    assert as_remembering(FlatProbe(law(), wall_force({}))) is not None
