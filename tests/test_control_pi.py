"""The asymmetric PI law (edgecut.control.pi) and the ``robust`` controller built on it."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from test_control import NOMINAL, FixedBelief, state

from edgecut.control import (
    CONTROLLERS,
    PIGains,
    TwoPhaseSchedule,
    UncertaintyFeedback,
    controller_spec,
    make_controller,
)
from edgecut.exceptions import InvalidValueError

GAINS = PIGains(back_gain=0.006, approach_gain=0.002, back_rate=0.04, approach_rate=0.01)


def pi_controller(p: float, gains: PIGains = GAINS, setpoint: float = 0.5) -> UncertaintyFeedback:
    sched = TwoPhaseSchedule.paper(toward_center=[0.0, 1.0, 0.0], gain=0.01, switch=0.5)
    return UncertaintyFeedback(
        FixedBelief(p),  # type: ignore[arg-type]
        sched,
        law="pi",
        setpoint=setpoint,
        pi=gains,
        max_bad_ticks=1000,
    )


def test_the_papers_law_is_the_special_case() -> None:
    paper = PIGains(0.02, 0.02, 0.0, 0.0, end_cap=0.01)
    for p in (0.0, 0.2, 0.5, 0.8, 1.0):
        s, s_i = paper.step(0.0, p - 0.5, 0.21, 0.95, 0.01)
        assert s == pytest.approx(2 * 0.01 * (p - 0.5))
        assert s_i == 0.0


def test_first_correction_is_proportional_then_the_integrator_learns_the_offset() -> None:
    ctl = pi_controller(1.0)
    offset, _ = ctl.correct(0, 0.1, state(1, t=0.0), NOMINAL)
    # No time has passed: only the back gain, 6 mm x 0.5 toward the centre (+y).
    np.testing.assert_allclose(offset, [0.0, 0.003, 0.0], atol=1e-15)
    offset, _ = ctl.correct(1, 0.1, state(2, t=0.2), NOMINAL)
    # 0.2 s at the back rate: 0.04 x 0.5 x 0.2 = 4 mm learned, plus the 3 mm.
    np.testing.assert_allclose(offset, [0.0, 0.007, 0.0], atol=1e-15)


def test_the_approach_side_uses_its_own_gains() -> None:
    ctl = pi_controller(0.0)
    ctl.correct(0, 0.1, state(1, t=0.0), NOMINAL)
    offset, _ = ctl.correct(1, 0.1, state(2, t=0.5), NOMINAL)
    # Toward the peel (-y): integrator 0.01 x 0.5 x 0.5 = 2.5 mm, proportional 1 mm.
    np.testing.assert_allclose(offset, [0.0, -0.0035, 0.0], atol=1e-15)


def test_the_integrator_holds_at_the_setpoint_and_counts_a_long_gap_as_max_dt() -> None:
    ctl = pi_controller(0.3, setpoint=0.3)
    for k in range(20):
        offset, _ = ctl.correct(k, 0.2, state(k + 1, t=0.21 * k), NOMINAL)
    np.testing.assert_allclose(offset, 0.0, atol=1e-15)
    s, s_i = GAINS.step(0.0, 0.5, 100.0, 0.2, 0.01)
    assert s_i == pytest.approx(0.04 * 0.5 * GAINS.max_dt)


def test_the_end_cap_holds_from_its_phase() -> None:
    ctl = pi_controller(1.0)
    for k in range(30):
        offset, _ = ctl.correct(k, 0.5, state(k + 1, t=0.21 * k), NOMINAL)
    assert np.linalg.norm(offset) == pytest.approx(0.01)
    offset, _ = ctl.correct(30, 0.95, state(31, t=0.21 * 30), NOMINAL)
    assert np.linalg.norm(offset) == pytest.approx(GAINS.end_cap)


@given(
    ps=st.lists(st.floats(-1.0, 2.0) | st.just(math.nan), min_size=1, max_size=40),
    dts=st.lists(st.floats(-1.0, 10.0), min_size=40, max_size=40),
    phases=st.lists(st.floats(0.0, 1.0), min_size=40, max_size=40),
)
@settings(max_examples=80, deadline=None)
def test_the_offset_stays_finite_within_the_gain_and_the_cap(
    ps: list[float], dts: list[float], phases: list[float]
) -> None:
    ctl = pi_controller(0.5)
    belief = ctl.classifier
    t = 0.0
    for k, p in enumerate(ps):
        belief.p = p  # type: ignore[attr-defined]
        t += dts[k]
        offset, _ = ctl.correct(k, phases[k], state(k + 1, t=t), NOMINAL)
        assert np.all(np.isfinite(offset))
        # A tick with an unusable belief holds the last correction (the safety rule).
        capped = phases[k] >= GAINS.end_phase and math.isfinite(p)
        limit = GAINS.end_cap if capped else 0.01
        assert np.linalg.norm(offset) <= limit + 1e-12
        assert abs(ctl._s) <= 0.01 + 1e-12


@pytest.mark.parametrize(
    ("kwargs", "needle"),
    [
        ({"back_gain": -0.001}, "back_gain"),
        ({"approach_rate": math.inf}, "approach_rate"),
        ({"end_cap": 0.0}, "end_cap"),
        ({"end_phase": 1.5}, "end_phase"),
        ({"max_dt": -1.0}, "max_dt"),
    ],
)
def test_bad_gains_are_refused_by_name(kwargs: dict, needle: str) -> None:
    fields = {
        "back_gain": 0.006,
        "approach_gain": 0.006,
        "back_rate": 0.04,
        "approach_rate": 0.04,
        **kwargs,
    }
    with pytest.raises(InvalidValueError, match=needle):
        PIGains(**fields)


def test_the_law_and_its_gains_come_together() -> None:
    sched = TwoPhaseSchedule.paper(toward_center=[0.0, 1.0, 0.0])
    with pytest.raises(InvalidValueError, match="PIGains"):
        UncertaintyFeedback(FixedBelief(), sched, law="pi")  # type: ignore[arg-type]
    with pytest.raises(InvalidValueError, match="law='pi'"):
        UncertaintyFeedback(FixedBelief(), sched, pi=GAINS)  # type: ignore[arg-type]


def test_robust_is_registered_and_the_papers_controller_is_unchanged() -> None:
    robust = controller_spec("robust")
    assert robust.law == "pi" and robust.direction == "radial" and robust.pi is not None
    paper = CONTROLLERS["paper"]
    assert (paper.law, paper.mode, paper.direction, paper.contact_gain, paper.pi) == (
        "proportional",
        "paper",
        "paper",
        0.0,
        None,
    )


def test_make_controller_takes_a_spec_outside_the_registry() -> None:
    import dataclasses

    from edgecut.medium import MediumClassifier, SnapshotDataset

    rng = np.random.default_rng(0)
    labels = np.array(["peel" if i % 2 else "pulp" for i in range(20)])
    snaps = rng.normal(0.0, 1.0, (20, 24, 7)) + (labels == "peel")[:, None, None]
    classifier_json = (
        MediumClassifier().fit_dataset(SnapshotDataset(snaps, labels, np.arange(20))).to_dict()
    )
    spec = dataclasses.replace(controller_spec("robust"), name="variant", setpoint=0.3)
    ctl = make_controller(spec, classifier_json, [0.0, 1.0, 0.0], center=[0.68, -0.06, -0.28])
    assert isinstance(ctl, UncertaintyFeedback)
    assert ctl.setpoint == 0.3 and ctl.law == "pi"
    assert spec.pi is not None and ctl.to_dict()["pi"]["back_rate"] == spec.pi.back_rate


def test_the_policy_search_maps_its_coordinates_into_valid_gains() -> None:
    import importlib.util
    from pathlib import Path

    path = Path(__file__).parent.parent / "scripts" / "tune_controller.py"
    spec = importlib.util.spec_from_file_location("tune_controller", path)
    assert spec is not None and spec.loader is not None
    tune = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(tune)
    start = tune.START
    assert tune._spec_from(np.zeros(7), start) == start  # 0 is the start point
    for x in np.random.default_rng(0).normal(0.0, 3.0, (50, 7)):
        s = tune._spec_from(x, start)  # PIGains validates every field
        assert 0.0 < s.setpoint < 1.0 and s.contact_gain > 0.0
        assert 0.005 <= s.pi.end_cap <= 0.01 and s.pi.back_gain <= 0.05
