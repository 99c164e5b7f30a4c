"""When a failure began (`edgecut.trial.failure_onset`): the entry that held the blade."""

from __future__ import annotations

import numpy as np
from _factories import random_record
from hypothesis import given, settings
from hypothesis import strategies as st

from edgecut.protocol import outcome_summary
from edgecut.trial import failure_onset, is_early_failure


def _stuck(depth: list[float], outcome_time: float, outcome: str = "stuck_in_peel"):
    """A record of len(depth) ticks 0.1 s apart, its peel depth per tick as given."""
    n = len(depth)
    rec = random_record(
        n,
        truth=lambda rng: {"peel_depth": np.asarray(depth, dtype=float)},
        outcome=outcome,
        outcome_time=outcome_time,
    )
    rec.t = np.arange(n) * 0.1
    return rec


def test_onset_is_the_start_of_the_last_run_in_the_peel() -> None:
    # A graze at 0.1-0.2 s, out, then the entry at 0.5 s that held the blade until 1.9 s.
    depth = [0, 1e-3, 1e-3, 0, 0, 1e-3, 2e-3, 3e-3, 4e-3, 5e-3] + [5e-3] * 10
    rec = _stuck(depth, outcome_time=1.9)
    assert failure_onset(rec) == rec.t[5]
    assert is_early_failure(rec)  # declared at 1.9 s, begun at 0.5 s


def test_a_late_entry_is_not_early_though_a_graze_was() -> None:
    depth = [0, 1e-3, 0] + [0] * 9 + [1e-3] * 8
    rec = _stuck(depth, outcome_time=1.9)
    assert failure_onset(rec) == rec.t[12]
    assert not is_early_failure(rec)


def test_ticks_after_the_outcome_are_ignored() -> None:
    depth = [0, 1e-3, 1e-3, 0, 0, 2e-3, 2e-3]
    assert failure_onset(_stuck(depth, outcome_time=0.25)) == 0.1


def test_other_outcomes_and_records_without_truth_keep_the_outcome_time() -> None:
    depth = [1e-3] * 20
    assert failure_onset(_stuck(depth, 1.5, outcome="segment_torn")) == 1.5
    assert failure_onset(_stuck(depth, 1.5, outcome="aborted")) == 1.5
    assert failure_onset(_stuck([0.0] * 20, 1.5)) == 1.5  # never in the peel: as declared
    bare = random_record(20, outcome="stuck_in_peel", outcome_time=0.15)
    assert failure_onset(bare) == 0.15
    assert is_early_failure(bare)


def test_a_success_is_never_an_early_failure() -> None:
    rec = _stuck([1e-3] * 5, outcome_time=0.4, outcome="success")
    assert not is_early_failure(rec)


def test_the_report_counts_failures_by_their_onset() -> None:
    held_late = _stuck([0] * 4 + [1e-3] * 26, outcome_time=2.9)  # entry at 0.4 s
    torn_early = _stuck([0.0] * 30, outcome_time=0.5, outcome="segment_torn")
    late = _stuck([0] * 15 + [1e-3] * 15, outcome_time=2.9)  # entry at 1.5 s
    summary = outcome_summary([held_late, torn_early, late, _stuck([0.0] * 30, 2.9, "success")])
    assert summary["early_failures"] == 2


@settings(max_examples=200, deadline=None)
@given(
    st.lists(st.sampled_from([0.0, 1e-4, 3e-3]), min_size=1, max_size=60),
    st.floats(0.0, 6.0),
)
def test_onset_is_a_tick_at_or_before_the_outcome(depth: list[float], outcome_time: float) -> None:
    rec = _stuck(depth, outcome_time)
    onset = failure_onset(rec)
    assert onset <= outcome_time
    ticks = rec.t[rec.t <= outcome_time]
    if onset != outcome_time:
        i = int(np.flatnonzero(np.isclose(rec.t, onset))[0])
        assert rec.truth["peel_depth"][i] > 0  # the run starts in the peel,
        assert i == 0 or rec.truth["peel_depth"][i - 1] == 0  # after a tick out of it,
        # and every tick from it to the last tick in the peel before the outcome is inside
        inside = np.asarray(rec.truth["peel_depth"][: len(ticks)]) > 0
        last = int(np.flatnonzero(inside)[-1])
        assert inside[i : last + 1].all()
