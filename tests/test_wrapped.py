"""edgecut.control.wrapped: what the retreat, the memory and the probe share."""

from __future__ import annotations

import pytest
from _factories import toy_classifier

from edgecut.control import ConstantSchedule, PathRecovery, UncertaintyFeedback
from edgecut.control.memory import FruitMemory
from edgecut.control.probe import FlatProbe
from edgecut.control.wrapped import WrappedFeedback
from edgecut.exceptions import InvalidValueError


def _law() -> UncertaintyFeedback:
    return UncertaintyFeedback(toy_classifier(), ConstantSchedule([0.0, 1.0, 0.0]))


WRAPPERS = (
    PathRecovery,
    FruitMemory,
    lambda inner: FlatProbe(inner, lambda state: state.effort[:3]),
)


@pytest.mark.parametrize("wrap", WRAPPERS)
def test_a_wrapper_shows_its_laws_events_and_abort_request(wrap) -> None:
    inner = _law()
    ctl = wrap(inner)
    assert isinstance(ctl, WrappedFeedback) and ctl.inner is inner
    inner.record_event(0.1, "probe", decision=3)
    inner.abort_reason = "the efforts were not finite"
    assert ctl.events == [{"t": 0.1, "what": "probe", "decision": 3}]
    assert ctl.abort_reason == "the efforts were not finite"


@pytest.mark.parametrize("wrap", WRAPPERS)
def test_a_wrapper_refuses_a_law_that_is_not_the_feedback(wrap) -> None:
    with pytest.raises(InvalidValueError, match="inner must be an UncertaintyFeedback; got str"):
        wrap("robust")
