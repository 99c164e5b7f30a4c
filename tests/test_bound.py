"""The success bound: fruits no correction within the gain can save (edgecut.sim.bound)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from edgecut.campaign import TrialSpec, trial_seed
from edgecut.config import Scenario
from edgecut.dmp import CartesianDMP
from edgecut.protocol import stage_seed
from edgecut.sim import CuttingEnv
from edgecut.sim.bound import PathClearance, path_clearance, success_bound
from edgecut.trial import run_trial

MM = 1e-3


def clearance(depth_mm: list[float], mid_mm: list[float] | None = None) -> PathClearance:
    depth = np.array(depth_mm) * MM
    mid = depth if mid_mm is None else np.array(mid_mm) * MM
    return PathClearance(
        seed=0,
        t=np.arange(len(depth)) * 0.1,
        depth=depth,
        mid_depth=mid,
        hold_depth=2 * MM,
        left_margin=8 * MM,
    )


@pytest.mark.parametrize(
    ("depth_mm", "mid_mm", "reason"),
    [
        ([2.5, 0.0, 0.0], None, "insertion"),  # started 2.5 mm into a peel that holds at 2
        ([0.0, 12.6, 0.0], None, "out_of_reach"),  # 10 mm gain + 2 mm hold + 0.5 mm slack
        ([0.0, 12.4, 0.0], None, None),  # within the slack
        ([0.0, 5.0, 12.6], None, "out_of_reach"),  # the deepest tick decides first
        ([0.0, 0.0, -20.0], [-1.0, -1.0, -20.0], None),
        ([0.0, -30.0, -30.0], [-1.0, -30.0, -30.0], "left_behind"),  # mean 13.3 mm beyond
        ([-1.0, 3.0, -2.0], None, None),
    ],
)
def test_each_reason_and_its_order(
    depth_mm: list[float], mid_mm: list[float] | None, reason: str | None
) -> None:
    assert clearance(depth_mm, mid_mm).lost(gain=0.01, goal_tolerance=0.01) == reason


def test_the_goal_binds_when_the_tolerance_is_below_the_gain() -> None:
    c = clearance([0.0, 3.0, 9.0])
    assert c.lost(gain=0.01, goal_tolerance=0.006) == "goal"  # 9 > 6 + 2 + 0.5
    assert c.lost(gain=0.01, goal_tolerance=0.01) is None
    assert c.lost(gain=0.004, goal_tolerance=0.01) == "out_of_reach"  # 9 > 4 + 2 + 0.5


@pytest.mark.parametrize(
    ("kwargs", "needle"),
    [
        ({"gain": -0.01, "goal_tolerance": 0.01}, "gain"),
        ({"gain": 0.01, "goal_tolerance": math.nan}, "goal_tolerance"),
        ({"gain": 0.01, "goal_tolerance": 0.01, "slack": -1.0}, "slack"),
    ],
)
def test_bad_limits_are_refused_by_name(kwargs: dict, needle: str) -> None:
    with pytest.raises(ValueError, match=needle):
        clearance([0.0]).lost(**kwargs)


@pytest.fixture(scope="module")
def world() -> tuple[Scenario, CuttingEnv, CartesianDMP, list[int]]:
    scenario = Scenario.default()
    env = CuttingEnv(scenario)
    dmp = CartesianDMP.from_dict(TrialSpec.from_scenario(scenario).dmp_dict)
    p_seed = stage_seed(scenario.seed, "paired")
    return scenario, env, dmp, [trial_seed(p_seed, i) for i in range(12)]


def test_the_nominal_path_is_laid_against_the_fruit(world: tuple) -> None:
    scenario, env, dmp, seeds = world
    c = path_clearance(env, dmp, seeds[0], every=25)
    assert c.t[0] == 0.0 and c.t[-1] == pytest.approx(dmp.tau_, abs=scenario.physics.control_dt)
    assert np.all(np.isfinite(c.depth)) and np.all(c.depth >= c.mid_depth)
    # The start is the knife where the operator inserted it: the depth the simulator reads.
    env.reset(seed=seeds[0])
    assert c.depth[0] == pytest.approx(env.truth.edge_depth, abs=1e-12)
    assert c.hold_depth == env.fruit.hold_depth
    with pytest.raises(ValueError, match="every"):
        path_clearance(env, dmp, seeds[0], every=0)


def test_a_fruit_lost_at_the_insertion_fails_there_and_the_bound_counts_it(world: tuple) -> None:
    _, env, dmp, seeds = world
    result = success_bound(env, dmp, seeds, gain=0.01)
    assert result["fruits"] == len(seeds)
    assert result["bound"] == len(seeds) - sum(result["lost"].values())
    lost = result["lost_seeds"].get("insertion", [])
    assert lost, "the first 12 paired fruits of the paper scenario hold one lost at insertion"
    rec = run_trial(env, dmp, None, seed=lost[0])
    assert rec.outcome == "stuck_in_peel" and rec.outcome_time < 0.05
