"""Controllers that remember the fruit: segments in order, the memory stored, resume mid-fruit."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from edgecut.campaign import CampaignError, TrialSpec, run_campaign, run_campaign_trial
from edgecut.config import Scenario, with_segments_per_fruit
from edgecut.exceptions import InvalidValueError, SimulationDiverged
from edgecut.robot import RobotState
from edgecut.seeding import fruit_rounds
from edgecut.store import TrialStore
from edgecut.trial import as_remembering

K = 3


class Tally:
    """A picklable remembering stand-in: its correction grows with the segments it has seen."""

    def __init__(self) -> None:
        self.seen = 0
        self.outcomes: list[str] = []
        self.tick_sum = 0.0

    def reset(self) -> None:
        self.tick_sum = 0.0

    def correct(
        self, time_index: int, phase: float, state: RobotState, nominal: np.ndarray
    ) -> tuple[np.ndarray, float]:
        self.tick_sum += float(state.effort[0])
        return np.array([0.0, 0.0, -0.0005 * self.seen * phase]), 0.5

    def begin_fruit(self) -> None:
        self.seen, self.outcomes = 0, []

    def end_segment(self, outcome: str) -> None:
        self.seen += 1
        self.outcomes.append(outcome)

    def memory_state(self) -> dict[str, Any]:
        return {"seen": self.seen, "outcomes": list(self.outcomes), "effort": self.tick_sum}

    def load_memory(self, state: dict[str, Any]) -> None:
        self.seen, self.outcomes = int(state["seen"]), list(state["outcomes"])


class Fails(Tally):
    """Fails its fruit's second segment (a diverged trial, as the simulator raises one)."""

    def correct(
        self, time_index: int, phase: float, state: RobotState, nominal: np.ndarray
    ) -> tuple[np.ndarray, float]:
        if self.seen == 1:
            raise SimulationDiverged("diverged on purpose")
        return super().correct(time_index, phase, state, nominal)


class Half:
    """Has two of the four memory methods."""

    def reset(self) -> None: ...

    def correct(self, *args: Any) -> tuple[np.ndarray, float]:
        return np.zeros(3), 0.5

    def begin_fruit(self) -> None: ...

    def end_segment(self, outcome: str) -> None: ...


def session(factory: Any = Tally, per_fruit: int = K) -> TrialSpec:
    """Tiny trials (a 0.6 s demonstration), ``per_fruit`` segments per fruit."""
    sc = Scenario.default()
    demo = sc.demonstration.model_copy(update={"duration": 0.6})
    sc = with_segments_per_fruit(sc.model_copy(update={"demonstration": demo}), per_fruit)
    return TrialSpec.from_scenario(
        sc, settle=0.05, controller_factory=factory, controller_name="tally"
    )


def tree(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*.parquet"))}


@given(
    st.lists(st.integers(0, 40), unique=True, max_size=30),
    st.integers(1, 6),
)
def test_fruit_rounds_run_each_segment_once_after_the_one_before(
    todo: list[int], per_fruit: int
) -> None:
    rounds = fruit_rounds(todo, per_fruit)
    flat = [i for r in rounds for i in r]
    assert sorted(flat) == sorted(todo)
    for r in rounds:  # one segment per fruit per round
        fruits = [i // per_fruit for i in r]
        assert len(fruits) == len(set(fruits))
    where = {i: n for n, r in enumerate(rounds) for i in r}
    for i in todo:  # a fruit's later segment runs in a later round
        if i + 1 in where and (i + 1) // per_fruit == i // per_fruit:
            assert where[i + 1] > where[i]


def test_remembering_controller_carries_its_memory_from_segment_to_segment(
    tmp_path: Path,
) -> None:
    recs = run_campaign(session(), 2 * K, store=tmp_path / "s", progress=False)
    assert [r.memory["seen"] for r in recs] == [1, 2, 3, 1, 2, 3]  # type: ignore[index]
    assert [len(r.memory["outcomes"]) for r in recs] == [1, 2, 3] * 2  # type: ignore[index]
    assert recs[2].memory["outcomes"] == [r.outcome for r in recs[:3]]  # type: ignore[index]
    # The correction depends on the memory: segment 1 run from an empty one differs.
    forgot = run_campaign_trial(session(), 1, {"seen": 0, "outcomes": []})
    assert forgot.seed == recs[1].seed and not np.array_equal(forgot.offset, recs[1].offset)
    back = TrialStore(tmp_path / "s").read(4)
    assert back.memory == json.loads(json.dumps(recs[4].memory))


def test_memory_campaign_does_not_depend_on_the_worker_count(tmp_path: Path) -> None:
    run_campaign(session(), 2 * K, store=tmp_path / "a", workers=1, progress=False)
    run_campaign(session(), 2 * K, store=tmp_path / "b", workers=2, progress=False)
    a, b = tree(tmp_path / "a"), tree(tmp_path / "b")
    assert a and a == b


def test_memory_campaign_resumes_mid_fruit_from_the_stored_memory(tmp_path: Path) -> None:
    whole = run_campaign(session(), 2 * K, store=tmp_path / "whole", progress=False)
    run_campaign(session(), K + 1, store=tmp_path / "part", progress=False)  # fruit 1: one
    resumed = run_campaign(session(), 2 * K, store=tmp_path / "part", resume=True, progress=False)
    assert tree(tmp_path / "whole") == tree(tmp_path / "part")
    assert [r.memory for r in resumed] == [json.loads(json.dumps(r.memory)) for r in whole]


def test_a_failed_segment_fails_the_rest_of_its_fruit(tmp_path: Path) -> None:
    with pytest.raises(CampaignError, match="segment 1 of its fruit failed first") as info:
        run_campaign(session(Fails), K, store=tmp_path / "f", progress=False)
    assert sorted(info.value.failures) == [1, 2]
    assert TrialStore(tmp_path / "f").indices() == [0]


def test_run_campaign_trial_refuses_a_wrong_memory() -> None:
    spec = session()
    with pytest.raises(InvalidValueError, match="first segment: it starts with no memory"):
        run_campaign_trial(spec, 0, {"seen": 0, "outcomes": []})
    with pytest.raises(InvalidValueError, match="needs the memory trial 0 left; got None"):
        run_campaign_trial(spec, 1)


def test_one_segment_per_fruit_stores_no_memory(tmp_path: Path) -> None:
    recs = run_campaign(session(per_fruit=1), 2, store=tmp_path / "one", progress=False)
    assert [r.memory for r in recs] == [None, None]
    assert TrialStore(tmp_path / "one").read(1).memory is None


def test_as_remembering_refuses_half_a_memory() -> None:
    assert as_remembering(None) is None
    assert as_remembering(object()) is None
    assert as_remembering(Tally()) is not None
    with pytest.raises(InvalidValueError, match="end_segment but not memory_state"):
        as_remembering(Half())


def test_store_refuses_a_memory_that_is_not_an_object(tmp_path: Path) -> None:
    import pyarrow.parquet as pq

    from edgecut.store import TRIAL_META_KEY, CorruptTrialWarning

    run_campaign(session(), 1, store=tmp_path / "s", progress=False)
    path = next((tmp_path / "s" / "data").rglob("*.parquet"))
    table = pq.read_table(path)
    meta = dict(table.schema.metadata)
    trial = json.loads(meta[TRIAL_META_KEY])
    trial["memory"] = [1, 2]
    meta[TRIAL_META_KEY] = json.dumps(trial).encode()
    pq.write_table(table.replace_schema_metadata(meta), path)
    with pytest.warns(CorruptTrialWarning, match="'memory' must be a JSON object"):
        assert TrialStore(tmp_path / "s").indices() == []
