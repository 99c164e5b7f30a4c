"""The controller's compiled tick (edgecut.control.compiled) against its Python path."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import pytest
from _factories import toy_classifier
from hypothesis import given, settings
from hypothesis import strategies as st

from edgecut.control import (
    PIGains,
    RadialSchedule,
    SideNormalSchedule,
    TwoPhaseSchedule,
    UncertaintyFeedback,
    jacobian_force_estimate,
)
from edgecut.control.compiled import fast_path
from edgecut.medium import HMMFilter, LogOddsFilter, MediumClassifier
from edgecut.robot import RobotState, pr2_right_arm

ARM = pr2_right_arm()
Q0 = np.array(ARM.posture)
START = ARM.fk(Q0)
FORCE = jacobian_force_estimate(ARM)


def _classifier(cls: type[MediumClassifier] = MediumClassifier) -> MediumClassifier:
    return toy_classifier(cls)


CLF = _classifier()
GAINS = PIGains(
    back_gain=0.004, approach_gain=0.006, back_rate=0.02, approach_rate=0.01,
    entry_bias=0.002, entry_phase=0.1,
)  # fmt: skip


def _radial() -> RadialSchedule:
    return RadialSchedule(START.position + [0.0, 0.06, -0.02], tool_point=[0.06, 0.0, -0.008])


def _paper() -> TwoPhaseSchedule:
    return TwoPhaseSchedule.paper([0.0, 1.0, 0.0])


_PI = {"law": "pi", "setpoint": 0.4, "pi": GAINS}
_CONTACT = {"contact_gain": 0.5, "force_estimate": FORCE}
_SERVO = {"law": "integral", "rate": 0.005, "setpoint": 0.3}
#: name: (schedule, belief filter, keyword arguments)
SETTINGS: dict[str, tuple[Callable[[], Any], Callable[[], Any] | None, dict[str, Any]]] = {
    "paper": (_paper, None, {}),
    "robust": (_radial, None, {**_CONTACT, **_PI}),
    "integral": (_paper, None, {**_SERVO, "force_estimate": FORCE, "force_limit": 40.0}),
    "contact-paper": (_paper, None, {**_CONTACT, "contact_gain": 0.8, "setpoint": 0.45}),
    "servo-contact": (_paper, lambda: LogOddsFilter(0.2), {**_SERVO, **_CONTACT}),
    "filtered-radial-pi": (_radial, HMMFilter, {**_CONTACT, **_PI}),
}


def controller(name: str, compiled: bool | None) -> UncertaintyFeedback:
    schedule, belief_filter, kwargs = SETTINGS[name]
    return UncertaintyFeedback(
        CLF,
        schedule(),
        belief_filter=None if belief_filter is None else belief_filter(),
        compiled=compiled,
        **kwargs,
    )


def _states(seed: int, n: int, scale: float) -> list[RobotState]:
    rng = np.random.default_rng(seed)
    return [
        RobotState(
            t=0.021 * i,
            q=Q0 + rng.normal(0.0, 0.1, 7),
            dq=np.zeros(7),
            effort=rng.normal(0.0, scale, 7),
            tool_pose=START,
            stamp=i,
        )
        for i in range(n)
    ]


def _run(ctl: UncertaintyFeedback, states: list[RobotState], nominal: np.ndarray) -> list:
    ctl.reset()
    out = []
    for i, s in enumerate(states):
        offset, p = ctl.correct(i % 24, i / len(states), s, nominal[i])
        filtered = None if ctl.belief_filter is None else ctl.belief_filter.belief  # type: ignore[attr-defined]
        d = ctl.tick_direction
        if d is not None:  # the direction the tick used, as the wrapper would work it out
            assert d == tuple(ctl.direction(i / len(states), s, nominal[i]).tolist())
        out.append((offset.tobytes(), p, ctl._s, ctl.abort_reason, len(ctl.events), filtered, d))
    return out


@pytest.mark.parametrize("name", sorted(SETTINGS))
@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), scale=st.sampled_from([0.5, 3.0, 30.0]))
def test_the_compiled_tick_is_the_python_path_to_the_bit(
    name: str, seed: int, scale: float
) -> None:
    states = _states(seed, 30, scale)
    rng = np.random.default_rng(seed + 1)
    nominal = np.tile(START.as_array(), (30, 1))
    nominal[:, :3] += rng.normal(0.0, 0.01, (30, 3))
    fast, ref = controller(name, None), controller(name, False)
    assert fast._fast is not None and ref._fast is None
    assert _run(fast, states, nominal) == _run(ref, states, nominal)


def test_faulty_ticks_take_the_python_path_and_record_the_same_events() -> None:
    states = _states(3, 12, 1.0)
    bad = list(states)
    for i, effort in ((2, [np.nan] * 7), (5, [1e308] * 7)):
        s = bad[i]
        object.__setattr__(s, "effort", np.array(effort))
    bad[7] = bad[6]  # a stale stamp
    nominal = np.tile(START.as_array(), (12, 1))
    for name in ("robust", "integral", "servo-contact"):
        fast, ref = controller(name, None), controller(name, False)
        assert _run(fast, bad, nominal) == _run(ref, bad, nominal)
        assert fast.events == ref.events and fast.bad_ticks == ref.bad_ticks >= 2
        ticks = _run(fast, bad, nominal)
        assert ticks[2][-1] is None and ticks[5][-1] is None  # held ticks: no direction
        assert ticks[0][-1] is not None


def test_a_force_over_the_limit_aborts_as_the_python_path_does() -> None:
    states = _states(4, 6, 40.0)  # large efforts: forces far above 1 N
    nominal = np.tile(START.as_array(), (6, 1))

    def limited(c: bool | None) -> UncertaintyFeedback:
        return UncertaintyFeedback(CLF, _paper(), force_estimate=FORCE, force_limit=1.0, compiled=c)

    fast, ref = limited(None), limited(False)
    assert _run(fast, states, nominal) == _run(ref, states, nominal)
    assert fast.abort_reason is not None and fast.abort_reason == ref.abort_reason


def test_a_time_index_outside_the_trained_range_is_held_as_before() -> None:
    fast, ref = controller("paper", None), controller("paper", False)
    s = _states(5, 1, 1.0)[0]
    for ctl in (fast, ref):
        ctl.reset()
        ctl.correct(40, 0.5, s, START.as_array())
    assert fast.events == ref.events and "classifier refused" in fast.events[0]["reason"]


def test_parts_the_kernel_does_not_know_keep_the_python_path() -> None:
    class Stub:
        def proba_one(self, effort: object, time_index: object) -> float:
            return 0.5

    class Tilted(RadialSchedule):
        def direction(self, *args: object, **kwargs: object) -> np.ndarray:
            return np.array([1.0, 0.0, 0.0])

    class Tempered(MediumClassifier):
        def proba_one(self, effort: object, time_index: object) -> float:
            return 0.5 * super().proba_one(effort, time_index)  # type: ignore[arg-type]

    box = (START.position - 0.1, START.position + 0.1)
    weighty = jacobian_force_estimate(ARM, compiled=False)
    assert fast_path(UncertaintyFeedback(CLF, _paper())) is not None
    for ctl in (
        UncertaintyFeedback(Stub(), _paper()),  # type: ignore[arg-type]
        UncertaintyFeedback(CLF, _paper(), workspace=box),
        UncertaintyFeedback(CLF, SideNormalSchedule()),
        UncertaintyFeedback(CLF, _paper(), contact_gain=0.5, force_estimate=weighty),
        UncertaintyFeedback(CLF, Tilted(START.position)),  # a direction of its own
        UncertaintyFeedback(_classifier(Tempered), _paper()),  # a belief of its own
    ):
        assert fast_path(ctl) is None and ctl._fast is None
