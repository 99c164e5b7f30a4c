"""The touch map: the envelope of a fruit's back-offs as a floor for its next segments."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from edgecut.control.touch_map import TouchMap
from edgecut.exceptions import InvalidValueError, ShapeError

offsets = st.lists(st.floats(-0.01, 0.012), min_size=2, max_size=40)


def segment(values: list[float]) -> tuple[np.ndarray, np.ndarray]:
    """A segment's trace: ``values`` at evenly spaced phases over [0.15, 1]."""
    return np.linspace(0.15, 1.0, len(values)), np.asarray(values)


def test_a_new_map_leaves_the_law_free() -> None:
    touch = TouchMap()
    assert all(touch.at(p) == -math.inf for p in np.linspace(0.0, 1.0, 21))


def test_the_floor_rises_ahead_of_where_the_law_backed_off() -> None:
    touch = TouchMap(cells=20, lead=0.1, scale=0.5, cap=0.008)
    phase = np.linspace(0.0, 1.0, 201)
    offset = np.where(np.abs(phase - 0.6) < 0.01, 0.006, 0.0)  # a back-off at 0.6
    touch.add(phase, offset)
    assert touch.at(0.6) == pytest.approx(0.003)
    assert touch.at(0.52) == pytest.approx(0.003)  # the look-ahead: before the touch
    assert touch.at(0.4) == -math.inf and touch.at(0.7) == -math.inf
    touch.reset()
    assert touch.at(0.6) == -math.inf


def test_the_floor_is_capped_and_push_raises_only_before_where_it_stuck() -> None:
    touch = TouchMap(cells=10, lead=0.2, scale=1.0, cap=0.005)
    touch.add(*segment([0.009] * 10))
    assert np.all(touch.floor <= 0.005 + 1e-15) and touch.at(0.5) == pytest.approx(0.005)
    touch = TouchMap(cells=10, lead=0.2, scale=1.0, cap=0.01)
    touch.add(np.array([0.1, 0.55]), np.array([0.002, 0.002]))
    before = touch.floor.copy()
    touch.push(0.55, 0.003)
    raised = touch.floor > before
    assert raised.any()
    cells = np.flatnonzero(raised) / 10
    assert cells.min() >= 0.55 - 0.2 - 0.1 and cells.max() <= 0.55
    assert touch.at(0.5) == pytest.approx(0.005)


@settings(max_examples=60, deadline=None)
@given(st.lists(offsets, min_size=1, max_size=4))
def test_the_floor_is_the_same_whatever_the_order_of_the_segments(traces: list) -> None:
    a, b = TouchMap(cells=25), TouchMap(cells=25)
    for values in traces:
        a.add(*segment(values))
    for values in reversed(traces):
        b.add(*segment(values))
    np.testing.assert_array_equal(a.floor, b.floor)
    assert np.all(a.floor >= 0.0) and np.all(a.floor <= a.cap)


@settings(max_examples=60, deadline=None)
@given(offsets, offsets)
def test_the_floor_never_falls_within_a_fruit(first: list, second: list) -> None:
    touch = TouchMap(cells=25)
    touch.add(*segment(first))
    before = touch.floor.copy()
    touch.add(*segment(second))
    assert np.all(touch.floor >= before)


def test_its_state_round_trips_and_bad_state_is_refused() -> None:
    touch = TouchMap(cells=10)
    touch.add(*segment([0.001, 0.004, 0.002]))
    other = TouchMap(cells=10)
    other.load(touch.to_dict())
    np.testing.assert_array_equal(other.floor, touch.floor)
    assert other.at(0.5) == touch.at(0.5)
    for bad in ({}, {"floor": [0.0] * 9}, {"floor": [math.nan] * 10}, {"floor": [-1.0] * 10}):
        with pytest.raises(InvalidValueError, match="touch map floor must be 10 numbers"):
            other.load(bad)


def test_bad_settings_and_inputs_name_what_was_wrong() -> None:
    with pytest.raises(InvalidValueError, match="cells"):
        TouchMap(cells=0)
    with pytest.raises(InvalidValueError, match="lead"):
        TouchMap(lead=2.0)
    with pytest.raises(InvalidValueError, match="scale"):
        TouchMap(scale=-0.1)
    with pytest.raises(InvalidValueError, match="cap"):
        TouchMap(cap=-0.001)
    with pytest.raises(ShapeError, match="one length"):
        TouchMap().add(np.zeros(3), np.zeros(4))
