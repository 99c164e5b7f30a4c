"""Fruit sessions on an arm (``edgecut.realarm.stored_trials``): the simulator's sessions.

The arm here is the simulator itself (a :class:`~edgecut.sim.CuttingEnv` is a ``Robot``), so
each segment run through the arm's path is compared with the campaign's
(:func:`edgecut.campaign.run_campaign`) trial by trial: the same seeds, segments, memory and
outcomes, and a session resumed mid-fruit from its store goes on from the stored memory.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from test_memory_campaign import K, Tally, session

from edgecut.campaign import run_campaign
from edgecut.dmp import CartesianDMP
from edgecut.exceptions import InvalidValueError
from edgecut.realarm.trials import next_segment, session_of, session_seeds, stored_trials
from edgecut.sim import CuttingEnv
from edgecut.store import TrialStore


def _on_arm(store: Path, n: int, places: list[tuple[int, int, int]] | None = None) -> list[Any]:
    spec = session()
    env = CuttingEnv(spec.scenario)
    seeds, segments = session_seeds(spec.campaign_seed, K, n)
    ts = TrialStore(store, config_hash=spec.scenario.config_hash(), campaign=spec.description())
    return stored_trials(
        env, CartesianDMP.from_dict(spec.dmp_dict), Tally(), ts, seeds, "tally",
        lambda _line: None, mode=spec.mode, settle=spec.settle,
        ik_iterations=spec.ik_iterations, posture_gain=spec.posture_gain,
        controller_name=spec.controller_name,
        **session_of(K, segments, None if places is None else lambda *a: places.append(a)),
    )  # fmt: skip


def _same(a: Any, b: Any) -> None:
    for name in ("seed", "outcome", "outcome_time", "fruit_index", "segment_index", "fruit_seed"):
        assert getattr(a, name) == getattr(b, name), name
    np.testing.assert_array_equal(a.offset, b.offset)
    np.testing.assert_array_equal(a.effort, b.effort)
    assert json.loads(json.dumps(a.memory)) == json.loads(json.dumps(b.memory))


def test_a_session_on_the_arm_is_the_campaigns_segment_for_segment(tmp_path: Path) -> None:
    places: list[tuple[int, int, int]] = []
    arm = _on_arm(tmp_path / "arm", 2 * K, places)
    campaign = run_campaign(session(), 2 * K, store=tmp_path / "sim", progress=False)
    for a, b in zip(arm, campaign, strict=True):
        _same(a, b)
    assert [r.memory["seen"] for r in arm] == [1, 2, 3, 1, 2, 3]
    assert places == [(f, k, K) for f in range(2) for k in range(K)]
    assert [r.fruit_index for r in arm] == [0, 0, 0, 1, 1, 1]


def test_a_session_on_the_arm_resumes_mid_fruit_from_its_store(tmp_path: Path) -> None:
    whole = _on_arm(tmp_path / "whole", 2 * K)
    _on_arm(tmp_path / "part", K + 1)  # the second fruit's first segment only
    places: list[tuple[int, int, int]] = []
    resumed = _on_arm(tmp_path / "part", 2 * K, places)
    assert places == [(1, 1, K), (1, 2, K)]  # only the segments not yet cut
    for a, b in zip(resumed, whole, strict=True):
        _same(a, b)


def test_a_later_segment_without_a_stored_memory_and_a_bad_session_are_refused(
    tmp_path: Path,
) -> None:
    spec = session()
    env = CuttingEnv(spec.scenario)
    dmp = CartesianDMP.from_dict(spec.dmp_dict)
    seeds, segments = session_seeds(spec.campaign_seed, K, 2)
    ts = TrialStore(tmp_path / "s", config_hash="x", campaign={})
    args = (env, dmp, Tally(), ts, seeds[1:], "tally", lambda _line: None)
    with pytest.raises(InvalidValueError, match="trial 0 is segment 1 of its fruit"):
        stored_trials(*args, per_fruit=K, segments=segments[1:], settle=spec.settle)
    with pytest.raises(InvalidValueError, match="expected one per seed"):
        stored_trials(*args, per_fruit=K, segments=segments, settle=spec.settle)
    with pytest.raises(InvalidValueError, match="with per_fruit 1"):
        stored_trials(*args, segments=segments[1:], settle=spec.settle)


def test_a_session_run_one_segment_at_a_time_is_the_campaigns(tmp_path: Path) -> None:
    spec = session()
    env = CuttingEnv(spec.scenario)
    dmp = CartesianDMP.from_dict(spec.dmp_dict)
    ts = TrialStore(tmp_path / "one", config_hash=spec.scenario.config_hash(), campaign={})
    kw = {"mode": spec.mode, "settle": spec.settle, "ik_iterations": spec.ik_iterations,
          "posture_gain": spec.posture_gain, "controller_name": spec.controller_name}  # fmt: skip
    # The person says: a new fruit, its next segments, a new fruit, its next segments.
    says = [True, False, False, True, False, False]
    one = [
        next_segment(env, dmp, Tally(), ts, spec.campaign_seed, new_fruit=new, **kw) for new in says
    ]
    campaign = run_campaign(session(), 2 * K, store=tmp_path / "sim", progress=False)
    for a, b in zip(one, campaign, strict=True):
        _same(a, b)
    assert [TrialStore(tmp_path / "one").read(i).memory for i in range(2 * K)] == [
        json.loads(json.dumps(r.memory)) for r in one
    ]
    with pytest.raises(InvalidValueError, match=f"fruit 1 has {K} segments, all cut"):
        next_segment(env, dmp, Tally(), ts, spec.campaign_seed, segments=K, **kw)
    plain = TrialStore(tmp_path / "plain", config_hash=spec.scenario.config_hash(), campaign={})
    plain.write(0, campaign[0].__class__(**{**campaign[0].__dict__, "fruit_index": None}))
    with pytest.raises(InvalidValueError, match="is not a fruit session's segment"):
        next_segment(env, dmp, Tally(), plain, spec.campaign_seed, **kw)
