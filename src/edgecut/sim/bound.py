r"""What no controller can do: the fruits a correction within the gain cannot save.

A controller of :mod:`edgecut.control` moves the blade at most its gain ``g`` (m) from the
nominal path (the DMP from the trial's start pose, uncorrected). Laying that path against a
fruit's true boundary shows, before any controller runs, the fruits the outcome rules of
:class:`~edgecut.sim.CuttingEnv` make lost whatever the controller does. Per tick the
*depth* is the signed distance to the boundary of the edge sample nearest the peel, the
one :class:`~edgecut.sim.TissueModel` checks (positive in the peel, m). A fruit is lost

* ``insertion``: when the knife starts deeper in the peel than the fruit's hold depth: the
  operator's insertion (``fruit.insertion_std``) put it there, and the outcome is decided
  before the path starts;
* ``out_of_reach``: when somewhere the path is deeper than ``g`` plus the hold depth: a
  correction of at most ``g`` leaves the edge held in the peel;
* ``goal``: when the path's end is deeper than ``goal_tolerance`` plus the hold depth: the
  edge must end within ``goal_tolerance`` of the nominal goal (else the cut is not
  completed) and not be held in the peel there;
* ``left_behind``: when, even with the full gain toward the peel wherever the path runs
  inside the pulp, the edge's mean margin would exceed the fruit's left margin.

The executed path is not exactly the nominal one plus the correction (the arm lags its
targets, the tissue pushes the blade): ``slack`` (m) is how far past a limit a fruit must
be to count as lost by the last three reasons. The insertion is exact (the outcome is
decided at the start pose). The other fruits are *not* sure successes: these are necessary
conditions, so the count of fruits not lost bounds from above the success of any controller
within the gain, on the same fruits, up to the slack. ``scripts/success_bound.py`` prints
it for a scenario; docs/control.md has it for the paper scenario.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from edgecut._validation import check_positive
from edgecut.robot import Pose

__all__ = ["PathClearance", "LossReason", "path_clearance", "success_bound"]

LossReason = Literal["insertion", "out_of_reach", "goal", "left_behind"]


@dataclass(frozen=True)
class PathClearance:
    """One fruit's nominal path against its boundary.

    Attributes:
        seed: The trial seed.
        t: (T,) times along the path (s), from 0 at the start pose.
        depth: (T,) signed depth (m) of the edge sample nearest the peel: + in the peel.
        mid_depth: (T,) signed depth (m) of the edge's middle (the pulp margin's sample).
        hold_depth: The fruit's hold depth (m): deeper in the peel, the blade is held.
        left_margin: The fruit's left margin (m): a larger mean margin leaves the segment.
    """

    seed: int
    t: np.ndarray
    depth: np.ndarray
    mid_depth: np.ndarray
    hold_depth: float
    left_margin: float

    def lost(self, gain: float, goal_tolerance: float, slack: float = 0.0005) -> LossReason | None:
        """Why no correction within ``gain`` (m) can save this fruit, or ``None``.

        The reasons are checked in the order of the module docstring; the first that holds
        (past its limit by more than ``slack``, m) is returned.
        """
        gain = check_positive(gain, "gain", allow_zero=True)
        goal_tolerance = check_positive(goal_tolerance, "goal_tolerance", allow_zero=True)
        slack = check_positive(slack, "slack", allow_zero=True)
        hold = self.hold_depth
        if self.depth[0] > hold:
            return "insertion"
        if float(self.depth.max()) > gain + hold + slack:
            return "out_of_reach"
        if float(self.depth[-1]) > goal_tolerance + hold + slack:
            return "goal"
        best_margin = np.maximum(-self.mid_depth - gain, 0.0)
        if float(best_margin.mean()) > self.left_margin + slack:
            return "left_behind"
        return None


def path_clearance(env: Any, dmp: Any, seed: int, every: int = 1) -> PathClearance:
    """The nominal path of trial ``seed`` against its fruit's boundary.

    Resets ``env`` (a :class:`~edgecut.sim.CuttingEnv`) with ``seed``, as
    :func:`edgecut.trial.run_trial` does, and rolls ``dmp`` (a fitted
    :class:`~edgecut.dmp.CartesianDMP`) out from the start pose at the control period
    (:meth:`~edgecut.dmp.CartesianDMP.rollout`; the DMP's step state is not touched); the
    arm does not move.

    Args:
        env: The simulator.
        dmp: The nominal DMP.
        seed: The trial seed.
        every: Keep every ``every``-th tick (>= 1); the last tick is always kept.
    """
    if isinstance(every, bool) or not isinstance(every, int) or every < 1:
        raise ValueError(f"every must be an int >= 1; got {every!r}")
    state = env.reset(seed=seed)
    fruit, tissue, knife = env.fruit, env.tissue, env.knife
    dt = float(env.control_dt)
    poses = dmp.rollout(dt, start=state.tool_pose.as_array()).y
    keep = list(range(0, len(poses), every))
    if keep[-1] != len(poses) - 1:
        keep.append(len(poses) - 1)
    mid = tissue.n_samples // 2
    depth = np.empty(len(keep))
    mid_depth = np.empty(len(keep))
    for j, i in enumerate(keep):
        pose = Pose.from_array(poses[i])
        rot = pose.matrix
        d = tissue.edge_depths(pose.position + rot @ knife.edge_mid_in_tool, rot[:, 0])
        depth[j] = float(d.max())
        mid_depth[j] = float(d[mid])
    return PathClearance(
        seed=int(seed),
        t=np.asarray(keep, dtype=np.float64) * dt,
        depth=depth,
        mid_depth=mid_depth,
        hold_depth=float(fruit.hold_depth),
        left_margin=float(fruit.left_margin),
    )


def success_bound(
    env: Any,
    dmp: Any,
    seeds: Iterable[int],
    gain: float,
    every: int = 10,
    slack: float = 0.0005,
) -> dict[str, Any]:
    """How many of the fruits of ``seeds`` a correction within ``gain`` (m) could save at most.

    ``every`` thins the path's ticks (:func:`path_clearance`), ``slack`` is
    :meth:`PathClearance.lost`'s.

    Returns:
        ``{"fruits", "bound", "bound_rate", "lost": {reason: count}, "lost_seeds":
        {reason: [seeds]}}``, the goal tolerance taken from ``env.scenario``.
    """
    tol = float(env.scenario.outcome.goal_tolerance)
    lost: Counter[str] = Counter()
    lost_seeds: dict[str, list[int]] = {}
    n = 0
    for seed in seeds:
        n += 1
        why = path_clearance(env, dmp, int(seed), every=every).lost(gain, tol, slack)
        if why is not None:
            lost[why] += 1
            lost_seeds.setdefault(why, []).append(int(seed))
    bound = n - sum(lost.values())
    return {
        "fruits": n,
        "bound": bound,
        "bound_rate": bound / n if n else math.nan,
        "gain": gain,
        "goal_tolerance": tol,
        "slack": slack,
        "lost": {k: lost.get(k, 0) for k in ("insertion", "out_of_reach", "goal", "left_behind")},
        "lost_seeds": lost_seeds,
    }
