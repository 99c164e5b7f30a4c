from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from edgecut.control import (
    ConstantSchedule,
    RadialSchedule,
    SideNormalSchedule,
    TwoPhaseSchedule,
    UncertaintyFeedback,
)
from edgecut.exceptions import InvalidValueError, ShapeError
from edgecut.robot import Pose, RobotState

NOMINAL = np.array([0.6, -0.1, -0.3, 1.0, 0.0, 0.0, 0.0])


class FixedBelief:
    """A classifier stub whose belief the test sets."""

    def __init__(self, p: float = 0.5) -> None:
        self.p = p
        self.calls = 0

    def proba_one(self, effort: np.ndarray, time_index: int) -> float:
        self.calls += 1
        if not np.all(np.isfinite(effort)):
            raise InvalidValueError("effort must be finite")
        return self.p


def state(stamp: int = 0, effort: object = None, t: float = 0.0) -> RobotState:
    eff = np.zeros(7) if effort is None else effort
    return RobotState(
        t=t, q=np.zeros(7), dq=np.zeros(7), effort=eff, tool_pose=Pose.identity(), stamp=stamp
    )


def raw_state(stamp: int, effort: np.ndarray) -> RobotState:
    """A state carrying efforts RobotState itself would refuse (as a buggy driver might)."""
    s = state(stamp)
    object.__setattr__(s, "effort", effort)
    return s


def paper_controller(p: float = 0.5, **kw: object) -> UncertaintyFeedback:
    sched = TwoPhaseSchedule.paper(toward_center=[0.0, 1.0, 0.0], gain=0.01, switch=0.5)
    return UncertaintyFeedback(FixedBelief(p), sched, **kw)  # type: ignore[arg-type]


def test_half_belief_gives_no_correction() -> None:
    ctl = paper_controller(0.5)
    offset, p = ctl.correct(0, 0.1, state(1), NOMINAL)
    assert p == 0.5
    np.testing.assert_array_equal(offset, np.zeros(3))


@pytest.mark.parametrize(("phase", "direction"), [(0.2, [0, 1, 0]), (0.7, [0, 0, 1])])
def test_certain_peel_gives_exactly_the_gain_along_the_schedule(
    phase: float, direction: list[float]
) -> None:
    ctl = paper_controller(1.0)
    offset, _ = ctl.correct(3, phase, state(1), NOMINAL)
    np.testing.assert_allclose(offset, 0.01 * np.array(direction), atol=1e-15)


def test_certain_pulp_moves_the_other_way() -> None:
    ctl = paper_controller(0.0)
    offset, _ = ctl.correct(3, 0.2, state(1), NOMINAL)
    np.testing.assert_allclose(offset, [0.0, -0.01, 0.0], atol=1e-15)


@pytest.mark.parametrize("switch", [0.0, 0.3, 0.5, 0.9, 1.0])
def test_switch_happens_at_the_configured_phase(switch: float) -> None:
    s = TwoPhaseSchedule(first=[1, 0, 0], second=[0, 0, 1], switch=switch)
    before = max(switch - 1e-9, 0.0)
    if switch > 0.0:
        np.testing.assert_array_equal(s.direction(before), [1, 0, 0])
    np.testing.assert_array_equal(s.direction(switch), [0, 0, 1] if switch < 1.0 else [0, 0, 1])


def test_tool_frame_schedule_rotates_with_the_tool() -> None:
    s = SideNormalSchedule(gain=0.01)
    rot = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])  # 90 deg about z
    np.testing.assert_allclose(s.direction(0.5, rot), [-1.0, 0.0, 0.0])
    with pytest.raises(InvalidValueError, match="tool_rotation"):
        s.direction(0.5)


def test_radial_schedule_points_from_the_tool_point_to_the_centre() -> None:
    # A tool point 8 mm below and 50 mm along x of the tool origin, the tool yawed 90 deg.
    s = RadialSchedule(center=[0.0, 0.0, 0.0], gain=0.01, tool_point=[0.05, 0.0, -0.008])
    yaw = Pose.from_array([0.0, -0.05, 0.0, math.sqrt(0.5), 0.0, 0.0, math.sqrt(0.5)])
    point = yaw.position + yaw.matrix @ s.tool_point  # (0, 0, -0.008)
    np.testing.assert_allclose(point, [0.0, 0.0, -0.008], atol=1e-15)
    np.testing.assert_allclose(s.direction(0.3, tool_pose=yaw), [0.0, 0.0, 1.0], atol=1e-12)
    # The direction follows the pose, whatever the phase.
    side = Pose.from_array([0.03, 0.0, 0.008, 1.0, 0.0, 0.0, 0.0])  # point at (0.08, 0, 0)
    np.testing.assert_allclose(s.direction(0.9, tool_pose=side), [-1.0, 0.0, 0.0], atol=1e-12)
    assert s.to_dict()["center"] == [0.0, 0.0, 0.0] and s.needs_pose


def test_radial_schedule_takes_the_pose_array_the_controller_has() -> None:
    s = RadialSchedule(center=[0.3, 0.1, -0.2], tool_point=[0.06, 0.0, -0.008])
    quat = np.array([0.9, 0.1, -0.3, 0.2])
    quat *= (1.0 + 1e-9) / np.linalg.norm(quat)  # unit within Pose's tolerance, not exactly
    a = np.concatenate([[0.5, -0.1, -0.25], quat])
    np.testing.assert_array_equal(
        s.direction(0.5, None, a), s.direction(0.5, None, Pose.from_array(a))
    )
    with pytest.raises(ShapeError, match=r"\(7,\)"):
        s.direction(0.5, None, a[:6])


def test_huge_finite_efforts_are_used_and_non_finite_ones_held() -> None:
    ctl = paper_controller(1.0)
    huge = np.full(7, 1e308)  # their sum overflows; every element is finite
    offset, p = ctl.correct(0, 0.2, raw_state(1, huge), NOMINAL)
    assert p == 1.0 and ctl.bad_ticks == 0
    for k, bad in enumerate(([np.inf] + [0.0] * 6, [np.nan] + [0.0] * 6), start=2):
        held, _ = ctl.correct(0, 0.2, raw_state(k, np.array(bad)), NOMINAL)
        np.testing.assert_array_equal(held, offset)
    assert ctl.bad_ticks == 2


def test_radial_schedule_refuses_a_missing_pose_or_a_point_at_the_centre() -> None:
    s = RadialSchedule(center=[0.1, 0.0, 0.0])
    with pytest.raises(InvalidValueError, match="tool_pose"):
        s.direction(0.5)
    with pytest.raises(InvalidValueError, match="undefined"):
        s.direction(0.5, tool_pose=Pose.from_array([0.1, 0, 0, 1, 0, 0, 0]))
    with pytest.raises(InvalidValueError, match="center"):
        RadialSchedule(center=[0.0, math.nan, 0.0])


@settings(max_examples=60, deadline=None)
@given(
    st.lists(st.floats(-0.2, 0.2), min_size=3, max_size=3),
    st.lists(st.floats(-1.0, 1.0), min_size=4, max_size=4).filter(
        lambda q: sum(v * v for v in q) > 1e-2
    ),
    st.floats(0.0, 1.0),
)
def test_radial_correction_moves_the_tool_point_straight_toward_the_centre(
    position: list[float], quat: list[float], p: float
) -> None:
    center = np.array([0.3, 0.1, -0.2])
    q = np.array(quat) / np.linalg.norm(quat)
    nominal = np.concatenate([position, q])
    sched = RadialSchedule(center, gain=0.01, tool_point=[0.06, 0.0, -0.008])
    ctl = UncertaintyFeedback(FixedBelief(p), sched)  # type: ignore[arg-type]
    offset, _ = ctl.correct(2, 0.4, state(1), nominal)
    pose = Pose.from_array(nominal)
    toward = center - (pose.position + pose.matrix @ sched.tool_point)
    toward /= np.linalg.norm(toward)
    # Along the direction to the centre, signed by the belief, and never past the gain.
    np.testing.assert_allclose(offset, 0.02 * (p - 0.5) * toward, atol=1e-12)
    assert np.linalg.norm(offset) <= 0.01 + 1e-12


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"direction": [0, 0, 0]}, "direction must be a non-zero"),
        ({"direction": [1, 0, 0], "gain": -0.01}, "gain must be finite and >= 0"),
        ({"direction": [1, 0, 0], "frame": "camera"}, "frame must be"),
    ],
)
def test_bad_schedules_are_refused(kwargs: dict[str, object], match: str) -> None:
    with pytest.raises(InvalidValueError, match=match):
        ConstantSchedule(**kwargs)  # type: ignore[arg-type]


@pytest.mark.parametrize("switch", [-0.1, 1.5, math.nan])
def test_switch_outside_unit_interval_is_refused(switch: float) -> None:
    with pytest.raises(InvalidValueError, match="switch must be in"):
        TwoPhaseSchedule(first=[1, 0, 0], second=[0, 0, 1], switch=switch)


def test_classifier_of_another_joint_count_is_refused() -> None:
    clf = FixedBelief()
    clf.n_joints_ = 6  # type: ignore[attr-defined]
    with pytest.raises(ShapeError, match="trained on 6 joints"):
        UncertaintyFeedback(clf, ConstantSchedule([1, 0, 0]))  # type: ignore[arg-type]


def test_object_without_proba_one_is_refused() -> None:
    with pytest.raises(InvalidValueError, match="proba_one"):
        UncertaintyFeedback(object(), ConstantSchedule([1, 0, 0]))  # type: ignore[arg-type]


def test_nan_effort_holds_last_correction_and_aborts_after_a_run() -> None:
    ctl = paper_controller(1.0, max_bad_ticks=3)
    good, _ = ctl.correct(0, 0.2, state(1), NOMINAL)
    bad = np.full(7, np.nan)
    for k in range(2):
        held, _ = ctl.correct(0, 0.2, raw_state(2 + k, bad), NOMINAL)
        np.testing.assert_array_equal(held, good)
        assert ctl.abort_reason is None
    ctl.correct(0, 0.2, raw_state(9, bad), NOMINAL)
    assert ctl.bad_ticks == 3
    assert ctl.abort_reason is not None and "3 ticks in a row" in ctl.abort_reason
    assert [e["what"] for e in ctl.events].count("held_correction") == 3


def test_stale_and_wrong_length_efforts_are_held() -> None:
    ctl = paper_controller(1.0)
    first, _ = ctl.correct(0, 0.2, state(5), NOMINAL)
    again, _ = ctl.correct(0, 0.2, state(5), NOMINAL)
    np.testing.assert_array_equal(first, again)
    assert "stale" in ctl.events[-1]["reason"]
    short, _ = ctl.correct(0, 0.2, raw_state(6, np.zeros(6)), NOMINAL)
    np.testing.assert_array_equal(short, first)
    assert "shape" in ctl.events[-1]["reason"]


def test_force_limit_aborts() -> None:
    ctl = paper_controller(
        0.5, force_limit=10.0, force_estimate=lambda s: np.array([0.0, 0.0, 25.0])
    )
    ctl.correct(0, 0.2, state(1), NOMINAL)
    assert ctl.abort_reason is not None and "25.0 N" in ctl.abort_reason


def test_contact_aware_belief_reads_a_push_toward_the_centre_as_peel() -> None:
    # 2 N back along d = +y (toward the centre) at 0.5 log-odds per newton: logit 0 -> 1.
    push = np.array([0.0, 2.0, 0.0])
    ctl = paper_controller(0.5, contact_gain=0.5, force_estimate=lambda s: push)
    offset, p = ctl.correct(0, 0.2, state(1), NOMINAL)
    assert p == pytest.approx(1.0 / (1.0 + math.exp(-1.0)))
    np.testing.assert_allclose(offset, [0.0, 0.02 * (p - 0.5), 0.0], atol=1e-15)
    # In the second half d is up: the same horizontal push no longer counts.
    _, p2 = ctl.correct(20, 0.7, state(2), NOMINAL)
    assert p2 == 0.5
    # A pull the other way reads as pulp.
    ctl.force_estimate = lambda s: -push
    _, p3 = ctl.correct(3, 0.2, state(3), NOMINAL)
    assert p3 == pytest.approx(1.0 / (1.0 + math.exp(1.0)))


def test_contact_aware_belief_refusals_and_bad_force() -> None:
    with pytest.raises(InvalidValueError, match="contact_gain=0.5 needs a force_estimate"):
        paper_controller(0.5, contact_gain=0.5)
    with pytest.raises(InvalidValueError, match="contact_gain"):
        paper_controller(0.5, contact_gain=-1.0, force_estimate=lambda s: np.zeros(3))
    ctl = paper_controller(
        1.0, contact_gain=0.5, force_estimate=lambda s: np.array([np.nan, 0.0, 0.0])
    )
    offset, _ = ctl.correct(0, 0.2, state(1), NOMINAL)
    np.testing.assert_array_equal(offset, np.zeros(3))  # held, not NaN
    assert ctl.bad_ticks == 1 and "force estimate" in ctl.events[-1]["reason"]
    assert ctl.to_dict()["contact_gain"] == 0.5


def test_workspace_box_holds() -> None:
    box = (NOMINAL[:3] - 0.002, NOMINAL[:3] + 0.002)
    ctl = paper_controller(1.0, workspace=box)
    offset, _ = ctl.correct(0, 0.2, state(1), NOMINAL)
    np.testing.assert_allclose(offset, [0.0, 0.002, 0.0], atol=1e-15)
    assert ctl.clamped_ticks == 1


class WildBelief:
    def __init__(self, p: float) -> None:
        self.p = p

    def proba_one(self, effort: np.ndarray, time_index: int) -> float:
        return self.p


@settings(max_examples=200, deadline=None)
@given(
    p=st.floats(allow_nan=True, allow_infinity=True),
    effort=st.lists(
        st.floats(allow_nan=True, allow_infinity=True, width=64), min_size=7, max_size=7
    ),
    phase=st.floats(0.0, 1.0),
    gain=st.floats(0.0, 0.1),
)
def test_clamps_hold_for_any_input(
    p: float, effort: list[float], phase: float, gain: float
) -> None:
    sched = TwoPhaseSchedule.paper([0.0, 1.0, 0.0], gain=gain)
    box = (NOMINAL[:3] - 0.005, NOMINAL[:3] + 0.005)
    ctl = UncertaintyFeedback(WildBelief(p), sched, workspace=box)  # type: ignore[arg-type]
    for stamp in range(3):
        offset, belief = ctl.correct(1, phase, raw_state(stamp, np.array(effort)), NOMINAL)
        assert np.all(np.isfinite(offset))
        assert np.linalg.norm(offset) <= gain + 1e-12
        target = NOMINAL[:3] + offset
        assert np.all(target >= box[0] - 1e-12) and np.all(target <= box[1] + 1e-12)
        assert math.isfinite(belief)


def servo(p: float, setpoint: float = 0.5, rate: float = 0.005) -> UncertaintyFeedback:
    sched = TwoPhaseSchedule.paper(toward_center=[0.0, 1.0, 0.0], gain=0.01, switch=0.5)
    return UncertaintyFeedback(
        FixedBelief(p),  # type: ignore[arg-type]
        sched,
        law="integral",
        rate=rate,
        setpoint=setpoint,
    )


def test_integral_law_holds_still_at_the_setpoint() -> None:
    ctl = servo(0.3, setpoint=0.3)
    for k in range(50):
        offset, _ = ctl.correct(0, 0.1, state(k, t=0.01 * k), NOMINAL)
    np.testing.assert_allclose(offset, 0.0, atol=1e-15)


def test_integral_law_moves_at_its_rate_and_stops_at_the_gain() -> None:
    ctl = servo(1.0, rate=0.005)
    offsets = [ctl.correct(0, 0.1, state(k, t=0.01 * k), NOMINAL)[0] for k in range(11)]
    # 10 ticks of 10 ms at 2 r (p - 0.5) = 5 mm/s: 0.5 mm toward the centre (+y).
    np.testing.assert_allclose(offsets[-1], [0.0, 0.0005, 0.0], atol=1e-12)
    for k in range(11, 800):
        offset, _ = ctl.correct(0, 0.1, state(k, t=0.01 * k), NOMINAL)
    np.testing.assert_allclose(offset, [0.0, 0.01, 0.0], atol=1e-12)


def test_integral_law_moves_toward_the_peel_below_the_setpoint() -> None:
    ctl = servo(0.1, setpoint=0.3)
    for k in range(11):
        offset, _ = ctl.correct(0, 0.1, state(k, t=0.01 * k), NOMINAL)
    np.testing.assert_allclose(offset, [0.0, -2 * 0.005 * 0.2 * 0.1, 0.0], atol=1e-12)


@given(
    ps=st.lists(
        st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.floats(0.0, 1.0)),
        min_size=1,
        max_size=40,
    ),
    dts=st.lists(st.floats(-1.0, 10.0), min_size=40, max_size=40),
)
@settings(max_examples=60)
def test_integral_law_stays_finite_and_within_the_gain(ps: list[float], dts: list[float]) -> None:
    belief = FixedBelief()
    sched = TwoPhaseSchedule.paper(toward_center=[0.0, 1.0, 0.0], gain=0.01, switch=0.5)
    ctl = UncertaintyFeedback(belief, sched, law="integral", rate=0.05, max_bad_ticks=100)  # type: ignore[arg-type]
    t = 0.0
    for k, p in enumerate(ps):
        belief.p = p
        t += dts[k]
        offset, _ = ctl.correct(0, 0.7, state(k + 1, t=t), NOMINAL)
        assert np.all(np.isfinite(offset))
        assert np.linalg.norm(offset) <= 0.01 + 1e-12


@pytest.mark.parametrize(
    ("kwargs", "needle"),
    [
        ({"law": "pid"}, "law"),
        ({"law": "integral"}, "rate"),
        ({"law": "integral", "rate": -1.0}, "rate"),
        ({"setpoint": 1.0}, "setpoint"),
        ({"setpoint": math.nan}, "setpoint"),
    ],
)
def test_bad_law_settings_are_refused_by_name(kwargs: dict, needle: str) -> None:
    sched = TwoPhaseSchedule.paper(toward_center=[0.0, 1.0, 0.0])
    with pytest.raises(InvalidValueError, match=needle):
        UncertaintyFeedback(FixedBelief(), sched, **kwargs)  # type: ignore[arg-type]


def test_recovery_backs_off_when_caught_then_re_enters_further_in() -> None:
    from edgecut.control import PathRecovery

    belief = FixedBelief(0.9)
    sched = TwoPhaseSchedule.paper(toward_center=[0.0, 1.0, 0.0], gain=0.01, switch=0.5)
    inner = UncertaintyFeedback(belief, sched, law="integral", rate=1e-9)  # type: ignore[arg-type]
    rec = PathRecovery(inner, trigger=0.75, trigger_time=0.05, back_time=0.1, bias=0.003)
    rates = []
    for k in range(40):
        if k == 12:
            belief.p = 0.5  # no longer caught
        rec.advance(0.01 * k)  # as run_trial does, every tick before the correction
        offset, _ = rec.correct(0, 0.2, state(k + 1, t=0.01 * k), NOMINAL)
        rates.append(rec.path_rate)
    # Caught after 0.05 s above the trigger: backwards for 0.1 s, then forwards again.
    assert rates[:5] == [1.0] * 5
    assert rates[5:15] == [-1.0] * 10
    assert rates[16:] == [1.0] * len(rates[16:])
    assert rec.tries == 1
    np.testing.assert_allclose(offset, [0.0, 0.003, 0.0], atol=1e-8)
    assert [e["what"] for e in rec.events] == ["retreat", "re_enter"]


def test_a_retreat_ends_on_the_clock_without_corrections_in_between() -> None:
    # The paper's loop corrects once per segment; a retreat started by one correction must
    # end after back_time of advance() calls, not wait for a correction that never comes.
    from edgecut.control import PathRecovery

    sched = TwoPhaseSchedule.paper(toward_center=[0.0, 1.0, 0.0], gain=0.01, switch=0.5)
    inner = UncertaintyFeedback(FixedBelief(1.0), sched)  # type: ignore[arg-type]
    rec = PathRecovery(inner, trigger_time=0.0, back_time=0.1, bias=0.002)
    rec.advance(0.0)
    rec.correct(0, 0.2, state(1, t=0.0), NOMINAL)
    assert rec.path_rate == -1.0
    rates = []
    for k in range(1, 16):
        rec.advance(0.01 * k)
        rates.append(rec.path_rate)
    assert rates[:9] == [-1.0] * 9 and rates[10:] == [1.0] * 5
    assert [e["what"] for e in rec.events] == ["retreat", "re_enter"]


def test_recovery_gives_up_after_its_tries() -> None:
    from edgecut.control import PathRecovery

    sched = TwoPhaseSchedule.paper(toward_center=[0.0, 1.0, 0.0], gain=0.01, switch=0.5)
    inner = UncertaintyFeedback(FixedBelief(1.0), sched)  # type: ignore[arg-type]
    rec = PathRecovery(inner, trigger_time=0.0, back_time=0.05, max_tries=2)
    backwards = 0
    for k in range(500):
        rec.advance(0.01 * k)
        offset, _ = rec.correct(0, 0.2, state(k + 1, t=0.01 * k), NOMINAL)
        backwards += rec.path_rate < 0
        assert np.linalg.norm(offset) <= 0.01 + 1e-12
    assert rec.tries == 2 and rec.path_rate == 1.0
    assert backwards == 2 * 5


@pytest.mark.parametrize(
    ("kwargs", "needle"),
    [
        ({"trigger": 1.0}, "trigger"),
        ({"back_time": 0.0}, "back_time"),
        ({"bias": -0.001}, "bias"),
        ({"max_tries": -1}, "max_tries"),
    ],
)
def test_bad_recovery_settings_are_refused_by_name(kwargs: dict, needle: str) -> None:
    from edgecut.control import PathRecovery

    with pytest.raises(InvalidValueError, match=needle):
        PathRecovery(paper_controller(), **kwargs)


def test_jacobian_force_estimate_returns_the_force_on_the_tool() -> None:
    from edgecut.control import jacobian_force_estimate
    from edgecut.robot.pr2 import pr2_right_arm

    arm = pr2_right_arm()
    q = np.asarray(arm.posture, dtype=np.float64)
    push = np.array([1.0, -3.0, 2.0])  # N, the world on the tool
    # In equilibrium the motors balance it: tau = -J^T [F; 0].
    tau = -arm.jacobian(q).T @ np.concatenate([push, np.zeros(3)])
    s = RobotState(t=0.0, q=q, dq=np.zeros(7), effort=tau, tool_pose=arm.fk(q), stamp=0)
    np.testing.assert_allclose(jacobian_force_estimate(arm)(s), push, atol=1e-9)


@settings(max_examples=60, deadline=None)
@given(
    dq=st.lists(st.floats(-0.6, 0.6), min_size=7, max_size=7),
    tau=st.lists(st.floats(-20.0, 20.0), min_size=7, max_size=7),
)
def test_the_compiled_force_estimate_is_the_reference_to_rounding(
    dq: list[float], tau: list[float]
) -> None:
    from edgecut.control import jacobian_force_estimate
    from edgecut.robot.pr2 import pr2_right_arm

    arm = pr2_right_arm()
    q = np.clip(np.asarray(arm.posture) + np.asarray(dq), arm.lower, arm.upper)
    s = RobotState(t=0.0, q=q, dq=np.zeros(7), effort=np.asarray(tau), tool_pose=arm.fk(q), stamp=0)
    jac = arm.jacobian(q)
    reference = jacobian_force_estimate(pr2_right_arm(), compiled=False)(s)
    fast = jacobian_force_estimate(arm)(s)
    assert np.all(np.isfinite(fast))
    if np.linalg.cond(jac @ jac.T) < 1e8:  # away from a singular posture: the same force
        np.testing.assert_allclose(fast, reference, rtol=1e-9, atol=1e-9)


def test_the_compiled_force_estimate_solves_a_singular_posture_by_least_squares() -> None:
    from edgecut.control import jacobian_force_estimate
    from edgecut.robot import ArmModel

    # A planar two-link arm: its Jacobian has rank 2 of 6, J Jᵀ is singular everywhere.
    xml = """<mujoco><worldbody><body name="a"><joint name="j1" axis="0 0 1"/>
      <geom type="capsule" size="0.02" fromto="0 0 0 0.3 0 0" mass="1"/>
      <body name="b" pos="0.3 0 0"><joint name="j2" axis="0 0 1"/>
      <geom type="capsule" size="0.02" fromto="0 0 0 0.2 0 0" mass="1"/>
      <site name="tool" pos="0.2 0 0"/></body></body></worldbody></mujoco>"""
    import mujoco

    arm = ArmModel(mujoco.MjModel.from_xml_string(xml), "tool")
    q = np.array([0.3, 0.7])
    tau = np.array([1.0, -0.5])
    s = RobotState(t=0.0, q=q, dq=np.zeros(2), effort=tau, tool_pose=arm.fk(q), stamp=0)
    expected = -np.linalg.lstsq(arm.jacobian(q).T, tau, rcond=None)[0][:3]
    np.testing.assert_allclose(jacobian_force_estimate(arm)(s), expected, atol=1e-12)


def test_a_scenario_naming_no_controller_is_refused_with_the_names_there_are() -> None:
    from edgecut.config import Scenario
    from edgecut.control import CONTROLLERS, check_scenario_controller
    from edgecut.exceptions import ConfigError

    base = Scenario.default()
    for name in ("none", *CONTROLLERS):
        control = base.control.model_copy(update={"controller": name})
        check_scenario_controller(base.model_copy(update={"control": control}))
    control = base.control.model_copy(update={"controller": "sevro"})
    typo = base.model_copy(update={"control": control})
    with pytest.raises(
        ConfigError, match=r"'f\.toml'.*control\.controller.*servo-recover.*'sevro'"
    ):
        check_scenario_controller(typo, "'f.toml'")
