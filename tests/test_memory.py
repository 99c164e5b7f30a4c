"""The controller with memory (edgecut.control.memory) and its boundary belief."""

from __future__ import annotations

import json
from typing import Any

import numpy as np
import pytest
from _factories import toy_classifier
from hypothesis import given, settings
from hypothesis import strategies as st

from edgecut.control import PIGains, RadialSchedule, UncertaintyFeedback, controller_spec
from edgecut.control.boundary_belief import BoundaryBelief, basis, fit_profile
from edgecut.control.contact_estimator import ContactEstimator, EstimatorGains
from edgecut.control.memory import FruitMemory, MemoryGains
from edgecut.exceptions import InvalidValueError, ShapeError
from edgecut.robot import RobotState, pr2_right_arm
from edgecut.trial import as_remembering

ARM = pr2_right_arm()
Q0 = np.array(ARM.posture)
START = ARM.fk(Q0)


CLF = toy_classifier()
GAINS = PIGains(
    back_gain=0.004, approach_gain=0.006, back_rate=0.02, approach_rate=0.01,
    entry_bias=0.002, entry_phase=0.1,
)  # fmt: skip


def robust_like() -> UncertaintyFeedback:
    schedule = RadialSchedule(START.position + [0.0, 0.06, -0.02], tool_point=[0.06, 0.0, -0.008])
    return UncertaintyFeedback(CLF, schedule, law="pi", setpoint=0.4, pi=GAINS)


def states(seed: int, n: int = 24) -> list[RobotState]:
    rng = np.random.default_rng(seed)
    return [
        RobotState(
            t=0.2 * i,
            q=Q0,
            dq=np.zeros(7),
            effort=rng.normal(0.0, 1.5, 7),
            tool_pose=START,
            stamp=i,
        )  # fmt: skip
        for i in range(n)
    ]


def run(ctl: object, seed: int) -> list[bytes]:
    nominal = START.as_array()
    ctl.reset()  # type: ignore[attr-defined]
    out = []
    entry = ctl.entry_offset(states(seed)[0], nominal)  # type: ignore[attr-defined]
    out.append(b"" if entry is None else entry.tobytes())
    for i, s in enumerate(states(seed)):
        offset, p = ctl.correct(i, i / 24, s, nominal)  # type: ignore[attr-defined]
        assert np.all(np.isfinite(offset))
        out.append(offset.tobytes())
    return out


# ----------------------------------------------------------------- the belief


def test_fit_profile_recovers_a_profile_and_refuses_what_it_cannot_fit() -> None:
    phase = np.linspace(0.0, 1.0, 24)
    w = np.array([0.003, -0.001, 0.0005])
    got = fit_profile(phase, basis(phase, 3) @ w, 3, ridge=1e-9)
    assert got is not None and np.allclose(got, w, atol=1e-9)
    assert fit_profile([0.5], [0.001], 2) is None
    assert fit_profile([0.5, np.nan], [0.001, 0.002], 2) is None
    with pytest.raises(ShapeError, match="phase and offset must be"):
        fit_profile([0.1, 0.2], [0.1], 2)


@settings(max_examples=40, deadline=None)
@given(
    st.lists(st.tuples(st.floats(-0.01, 0.01), st.floats(-0.01, 0.01)), min_size=1, max_size=6),
    st.randoms(use_true_random=False),
)
def test_the_belief_does_not_depend_on_the_order_of_the_segments(
    segments: list[tuple[float, float]], rnd: object
) -> None:
    a, b = (
        BoundaryBelief([0.004, 0.003], [0.002, 0.002]),
        BoundaryBelief([0.004, 0.003], [0.002, 0.002]),
    )
    shuffled = list(segments)
    rnd.shuffle(shuffled)  # type: ignore[attr-defined]
    for w in segments:
        a.add(w)
    for w in shuffled:
        b.add(w)
    (ma, ca), (mb, cb) = a.posterior(), b.posterior()
    assert np.allclose(ma, mb, atol=1e-15) and np.allclose(ca, cb)


@settings(max_examples=40, deadline=None)
@given(st.floats(-0.008, 0.008), st.integers(1, 8))
def test_the_belief_narrows_and_moves_toward_what_the_segments_showed(
    offset: float, n: int
) -> None:
    belief = BoundaryBelief([0.004], [0.002])
    _, std0 = belief.predict([0.5])
    for _ in range(n):
        belief.add([offset])
    mean, std = belief.predict([0.5])
    # The conjugate mean: n / (n + s²/σ0²) of the way from the prior mean to the data.
    assert mean[0] == pytest.approx(offset * n / (n + 0.25), abs=1e-12)
    assert std[0] < std0[0]
    assert std[0] >= 0.002 * (1.0 - 1e-12)  # never below a segment's own spread


def test_the_belief_round_trips_and_refuses_a_bad_state() -> None:
    belief = BoundaryBelief([0.004, 0.003], [0.002, 0.002])
    belief.add([0.001, -0.002])
    other = BoundaryBelief([0.004, 0.003], [0.002, 0.002])
    other.load(json.loads(json.dumps(belief.to_dict())))
    assert np.array_equal(other.posterior()[0], belief.posterior()[0])
    with pytest.raises(InvalidValueError, match="n_segments and sum_measured"):
        other.load({"n_segments": 1})
    with pytest.raises(InvalidValueError, match="n_segments must be an int >= 0"):
        other.load({"n_segments": -1, "sum_measured": [0.0, 0.0]})
    with pytest.raises(InvalidValueError, match="sum_measured must be 2 finite numbers"):
        other.load({"n_segments": 1, "sum_measured": [0.0, float("nan")]})
    with pytest.raises(ShapeError, match="measured must have shape"):
        belief.add([0.0])
    with pytest.raises(InvalidValueError, match="prior_std must be finite and > 0"):
        BoundaryBelief([0.0], [0.001])


# ----------------------------------------------------------------- the controller


def test_a_fruits_first_segment_is_the_wrapped_law_to_the_bit() -> None:
    memory = FruitMemory(robust_like())
    memory.begin_fruit()
    assert run(memory, 3) == run(robust_like(), 3)


def test_after_a_good_segment_the_law_stays_inside_the_fruits_corridor() -> None:
    memory = FruitMemory(
        robust_like(), MemoryGains(n_coef=2, width=0.001, caution=0.0, ceiling=True)
    )
    memory.begin_fruit()
    run(memory, 3)
    memory.end_segment("stuck_in_peel")  # a failed segment is no good path
    assert memory.belief.n_segments == 0 and memory.corridor(0.5) == (-np.inf, np.inf)
    run(memory, 3)
    memory.end_segment("success")
    assert memory.belief.n_segments == 1
    free = run(robust_like(), 5)
    held = run(memory, 5)
    assert held != free
    d = memory.inner.direction(0.5, states(5)[0], START.as_array())
    for i, b in enumerate(held[1:]):
        s = float(np.frombuffer(b, dtype=np.float64) @ d)
        low, high = memory.corridor(i / 24)
        assert low - 1e-12 <= s <= high + 1e-12
        assert high - low == pytest.approx(0.002)


def test_outcomes_shift_the_corridor_within_its_bounds() -> None:
    memory = FruitMemory(robust_like(), MemoryGains(stuck_step=0.001, max_shift=0.0015))
    memory.begin_fruit()
    memory.end_segment("stuck_in_peel")
    assert memory.shift == pytest.approx(0.001)
    memory.end_segment("stuck_in_peel")
    assert memory.shift == pytest.approx(0.0015)
    memory.end_segment("segment_torn")
    assert memory.shift == pytest.approx(0.0005)
    memory.end_segment("unknown")
    assert memory.shift == pytest.approx(0.0005)
    for _ in range(4):
        memory.end_segment("segment_torn")
    assert memory.shift == pytest.approx(-0.0015)
    with pytest.raises(InvalidValueError, match="outcome must be one of"):
        memory.end_segment("burnt")


def test_the_memory_resumes_to_the_bit_and_refuses_a_bad_state() -> None:
    a = FruitMemory(robust_like())
    a.begin_fruit()
    run(a, 1)
    a.end_segment("success")
    a.end_segment("stuck_in_peel")
    b = FruitMemory(robust_like())
    b.load_memory(json.loads(json.dumps(a.memory_state())))
    assert run(a, 2) == run(b, 2)
    with pytest.raises(InvalidValueError, match="object with belief and shift"):
        b.load_memory({"shift": 0.0})
    with pytest.raises(InvalidValueError, match="memory shift must be a number"):
        b.load_memory({"belief": a.belief.to_dict(), "shift": "wide"})
    with pytest.raises(InvalidValueError, match="memory shift"):
        b.load_memory({"belief": a.belief.to_dict(), "shift": 1.0})


TOUCH = MemoryGains(corridor=False, touch=True, touch_from="stuck", touch_scale=1.0,
                    stuck_push=0.002, touch_cap=0.01)  # fmt: skip


def test_the_touch_map_learns_only_from_stuck_segments_and_keeps_the_law_above_it() -> None:
    memory = FruitMemory(robust_like(), TOUCH)
    memory.begin_fruit()
    assert run(memory, 3) == run(robust_like(), 3)  # nothing learnt: robust to the bit
    memory.end_segment("success")  # touch_from="stuck": a good segment teaches it nothing
    assert memory.touch is not None and not memory.touch.floor.any()
    assert run(memory, 4) == run(robust_like(), 4)
    memory.end_segment("stuck_in_peel")
    assert memory.touch.floor.max() > 0.0
    held = run(memory, 5)
    d = memory.inner.direction(0.5, states(5)[0], START.as_array())
    for i, b in enumerate(held[1:]):
        floor = memory.touch.at(i / 24)
        s = float(np.frombuffer(b, dtype=np.float64) @ d)
        assert s >= floor - 1e-12
    state = json.loads(json.dumps(memory.memory_state()))
    other = FruitMemory(robust_like(), TOUCH)
    other.load_memory(state)
    assert run(memory, 6) == run(other, 6)
    del state["touch"]
    with pytest.raises(InvalidValueError, match="memory must have touch"):
        other.load_memory(state)
    memory.begin_fruit()
    assert not memory.touch.floor.any()


def test_the_measured_offsets_are_the_ticks_own_projections() -> None:
    memory = FruitMemory(robust_like())
    memory.begin_fruit()
    offsets = run(memory, 7)[1:]
    phase, s = memory._offsets()
    d = memory.inner.direction(0.5, states(7)[0], START.as_array()).tolist()
    ticks = [i for i in range(24) if i / 24 >= memory.gains.from_phase]
    assert phase.tolist() == [i / 24 for i in ticks]
    for i, value in zip(ticks, s.tolist(), strict=True):
        ox, oy, oz = np.frombuffer(offsets[i], dtype=np.float64).tolist()
        assert value == ox * d[0] + oy * d[1] + oz * d[2]


def test_memory_gains_refuse_bad_values() -> None:
    with pytest.raises(InvalidValueError, match="n_coef"):
        MemoryGains(n_coef=0)
    with pytest.raises(InvalidValueError, match="n_coef must be an int"):
        MemoryGains(n_coef=1.5)  # type: ignore[arg-type]
    with pytest.raises(InvalidValueError, match="prior_std"):
        MemoryGains(prior_std=0.0)
    with pytest.raises(InvalidValueError, match="caution"):
        MemoryGains(caution=-1.0)
    with pytest.raises(InvalidValueError, match="touch_from must be"):
        MemoryGains(touch=True, touch_from="often")
    with pytest.raises(InvalidValueError, match="touch_scale"):
        MemoryGains(touch_scale=1.5)
    with pytest.raises(InvalidValueError, match="inner must be an UncertaintyFeedback"):
        FruitMemory(object())  # type: ignore[arg-type]


def test_memory_is_registered_and_remembers() -> None:
    spec = controller_spec("memory")
    robust = controller_spec("robust")
    assert spec.memory is not None and spec.pi == robust.pi and spec.law == robust.law
    assert as_remembering(FruitMemory(robust_like())) is not None
    assert as_remembering(robust_like()) is None


# ----------------------------------------------------------------- the RoboNinja-style peer


def _pushing(push_from: int, magnitude: float) -> Any:
    """A force estimate pushing the blade back along the normal from tick ``push_from`` on."""
    schedule = RadialSchedule(START.position + [0.0, 0.06, -0.02], tool_point=[0.06, 0.0, -0.008])
    d = schedule.direction(0.0, None, START.as_array())

    def force(state: RobotState) -> np.ndarray:
        return d * (magnitude if state.stamp >= push_from else 0.0)

    return schedule, force


def _drive(ctl: ContactEstimator, n: int = 40) -> list[np.ndarray]:
    ctl.reset()
    ctl.entry_offset(states(0, 1)[0], START.as_array())
    return [ctl.correct(i, i / n, s, START.as_array())[0] for i, s in enumerate(states(0, n))]


def test_the_estimator_backs_off_at_a_contact_and_remembers_it() -> None:
    schedule, force = _pushing(10, 10.0)
    ctl = ContactEstimator(schedule, force, EstimatorGains(tolerance=0.002, tolerance_step=0.001))
    ctl.begin_fruit()
    out = _drive(ctl)
    assert all(np.all(np.isfinite(o)) for o in out)
    assert [e["what"] for e in ctl.events] == ["contact"]  # one onset, however long it lasts
    assert ctl.tolerance == pytest.approx(0.003)
    ctl.end_segment("success")
    state = json.loads(json.dumps(ctl.memory_state()))
    assert len(state["points"]) == 1
    other = ContactEstimator(schedule, force)
    other.load_memory(state)
    other.reset()
    ctl.reset()  # the next segment: both fit the fruit's points as earlier segments' ones
    assert other.estimate(0.3) == pytest.approx(ctl.estimate(0.3)) and other.estimate(0.3) != 0
    # Without the memory calls (one segment per fruit) every trial starts from the prior.
    fresh = ContactEstimator(schedule, force)
    _drive(fresh)
    fresh.reset()
    assert fresh.estimate(0.3) == 0.0


def test_a_one_tick_spike_is_no_contact() -> None:
    schedule = RadialSchedule(START.position + [0.0, 0.06, -0.02], tool_point=[0.06, 0.0, -0.008])
    d = schedule.direction(0.0, None, START.as_array())

    def spike(state: RobotState) -> np.ndarray:
        return d * (20.0 if state.stamp in (5, 9, 10) else 0.0)

    ctl = ContactEstimator(schedule, spike, EstimatorGains(contact_ticks=3))
    _drive(ctl)
    assert ctl.events == [] and ctl.tolerance == pytest.approx(ctl.gains.tolerance)
    with pytest.raises(InvalidValueError, match="contact_ticks must be an int >= 1"):
        EstimatorGains(contact_ticks=0)


def test_the_estimator_never_commands_a_nan_and_aborts_on_bad_efforts() -> None:
    schedule, force = _pushing(0, 0.0)
    ctl = ContactEstimator(schedule, force, max_bad_ticks=3)
    ctl.reset()
    bad = states(0, 4)
    for s in bad:
        object.__setattr__(s, "effort", np.full(7, np.nan))
    for i, s in enumerate(bad):
        offset, _ = ctl.correct(i, i / 4, s, START.as_array())
        assert np.all(np.isfinite(offset))
    assert ctl.abort_reason is not None and "unusable ticks" in ctl.abort_reason
    with pytest.raises(InvalidValueError, match="list of \\[phase, offset\\] pairs"):
        ctl.load_memory({"points": [[0.1, float("nan")]]})
    with pytest.raises(InvalidValueError, match="force_estimate must be callable"):
        ContactEstimator(schedule, None)  # type: ignore[arg-type]
    with pytest.raises(InvalidValueError, match="contact_force"):
        EstimatorGains(contact_force=0.0)


def test_roboninja_is_registered() -> None:
    spec = controller_spec("roboninja")
    assert spec.estimator is not None and spec.mode == "continuous"


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(-0.01, 0.01), min_size=1, max_size=4), st.floats(0.0, 1.0))
def test_the_scalar_profile_is_the_legendre_basis(coefs: list[float], phase: float) -> None:
    from edgecut.control.memory import _profile

    expected = float(basis(phase, len(coefs))[0] @ np.array(coefs))
    assert _profile(tuple(coefs), phase) == pytest.approx(expected, abs=1e-15)
