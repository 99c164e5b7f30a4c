"""The success bound's search through the simulator, and the shares of the bound.

:func:`simulator_search` is the ``search`` of :func:`edgecut.sim.bound.success_bound`: on a
fruit the bound's geometry calls lost it runs candidate paths within the gain through the
real simulator with the trial's own loop (:func:`edgecut.trial.run_trial`, continuous
mode, the scenario's settle), so the deformed boundary, the blade's flexure, the arm's lag
and the outcome checks are the trials' own. The candidates, tried in turn until one cuts
the fruit:

1. two *ground-truth servos* (oracles no controller has): every tick the offset along the
   fruit's true radius moves toward the edge depth ``-0.5`` mm, then ``-1.5`` mm, read
   from :attr:`~edgecut.sim.CuttingEnv.truth`;
2. the geometry's own schedule: at each tick the clear offset of least norm
   (:meth:`~edgecut.sim.bound.PathClearance.clear`), smoothed;
3. the constant offsets of half the gain along the radius, inward and outward.

Every candidate's offset is at most the gain, and at most 0.9 of the goal tolerance over
the path's last tenth (the edge must end near the nominal goal). :func:`shares` splits
each controller's successes into those on fruits the bound counts savable (the share's
numerator) and those beyond it (the bound's remaining slack, measured).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np

from edgecut.robot import Pose, RobotState
from edgecut.sim.bound import PathClearance, Search
from edgecut.trial import TrialRecord, run_trial

__all__ = ["SessionEnv", "later_shares", "simulator_search", "shares"]

SERVO_TARGETS = (-0.0005, -0.0015)
"""Edge depths (m) the ground-truth servos hold (just inside the pulp)."""

SERVO_RATE = 0.5
"""Fraction of the depth error the servo corrects per tick."""


class _Oracle:
    """A correction within ``gain`` (m) along the fruit's true radius: a servo or a schedule.

    ``target`` set: the ground-truth servo holding that edge depth; else ``schedule``, a
    (T, 3) offset per tick of the nominal path (``phase`` indexes it).
    """

    def __init__(
        self,
        env: Any,
        gain: float,
        tolerance: float,
        target: float | None = None,
        schedule: np.ndarray | None = None,
    ) -> None:
        self.env, self.gain, self.tolerance = env, gain, tolerance
        self.target, self.schedule = target, schedule
        self._r = 0.0

    def reset(self) -> None:
        self._r = 0.0

    def _limit(self, phase: float) -> float:
        end = min(self.gain, 0.9 * self.tolerance)
        if phase <= 0.9:
            return self.gain
        return self.gain + (end - self.gain) * min(1.0, (phase - 0.9) / 0.1)

    def correct(
        self, time_index: int, phase: float, state: RobotState, nominal: np.ndarray
    ) -> tuple[np.ndarray, float]:
        limit = self._limit(phase)
        if self.schedule is not None:
            i = min(int(round(phase * (len(self.schedule) - 1))), len(self.schedule) - 1)
            off = self.schedule[i]
            norm = float(np.linalg.norm(off))
            return (off * (limit / norm) if norm > limit else off.copy()), math.nan
        env = self.env
        pose = Pose.from_array(nominal)
        edge = pose.position + pose.matrix @ env.knife.edge_mid_in_tool
        out = edge - env.fruit.center
        out = out / max(float(np.linalg.norm(out)), 1e-9)
        truth = env.truth
        if truth is not None and truth.medium != "air" and math.isfinite(truth.edge_depth):
            assert self.target is not None
            self._r += SERVO_RATE * (self.target - float(truth.edge_depth))
        self._r = float(np.clip(self._r, -limit, limit))
        return self._r * out, math.nan


def _schedule(clearance: PathClearance, n_path: int, slack: float) -> np.ndarray:
    """(n_path + 1, 3) the clear offset of least norm per tick, interpolated and smoothed."""
    clear = clearance.clear(slack)
    idx = np.where(clear.any(axis=1), clear.argmax(axis=1), 0)  # rows sorted by norm
    offs = clearance.offsets[idx]
    t = clearance.t / max(float(clearance.t[-1]), 1e-12)
    grid = np.linspace(0.0, 1.0, n_path + 1)
    dense = np.stack([np.interp(grid, t, offs[:, k]) for k in range(3)], axis=1)
    width = 9
    kernel = np.ones(width) / width
    padded = np.pad(dense, ((width // 2, width // 2), (0, 0)), mode="edge")
    return np.stack([np.convolve(padded[:, k], kernel, mode="valid") for k in range(3)], axis=1)


def simulator_search(
    env: Any, dmp: Any, gain: float, slack: float = 0.0005, settle: float = 0.2
) -> Search:
    """The ``search`` of :func:`~edgecut.sim.bound.success_bound` in ``env`` (module docstring).

    Args:
        env: The simulator (:class:`~edgecut.sim.CuttingEnv`); its trials are run in it.
        dmp: The nominal DMP.
        gain: The gain (m).
        slack: The geometry's slack (m), for its schedule.
        settle: The trial's settle (s).
    """
    tol = float(env.scenario.outcome.goal_tolerance)
    n_path = int(math.ceil(float(dmp.tau_) / float(env.control_dt) - 1e-9))

    def search(seed: int, clearance: PathClearance) -> bool:
        candidates = [_Oracle(env, gain, tol, target=t) for t in SERVO_TARGETS]
        candidates.append(_Oracle(env, gain, tol, schedule=_schedule(clearance, n_path, slack)))
        env.reset(seed=seed)
        start = env.start_pose.position + env.start_pose.matrix @ env.knife.edge_mid_in_tool
        radial = start - np.asarray(env.fruit.center, dtype=np.float64)
        radial /= max(float(np.linalg.norm(radial)), 1e-9)
        for sign in (-1.0, 1.0):
            const = np.tile(sign * 0.5 * gain * radial, (n_path + 1, 1))
            candidates.append(_Oracle(env, gain, tol, schedule=const))
        for oracle in candidates:
            rec = run_trial(
                env, dmp, oracle, seed=seed, mode="continuous", settle=settle,
                controller_name="bound_search",
            )  # fmt: skip
            if rec.outcome == "success":
                return True
        return False

    return search


class SessionEnv:
    """A simulator whose ``reset(seed=...)`` cuts the fruit-session segment ``seed`` names.

    :func:`~edgecut.sim.bound.success_bound` and :func:`simulator_search` know trials by
    their seeds; in a fruit session a segment's seed alone does not draw its fruit. This
    wraps a :class:`~edgecut.sim.CuttingEnv` so that a reset with a seed of ``segments``
    (segment seed to ``(fruit_seed, segment index)``,
    :func:`edgecut.seeding.trial_session`'s) cuts that segment; everything else is the
    simulator's own.
    """

    def __init__(self, env: Any, segments: Mapping[int, tuple[int, int]]) -> None:
        self._env = env
        self._segments = dict(segments)

    def reset(self, *, seed: int | None = None, segment: tuple[int, int] | None = None) -> Any:
        """The simulator's reset, with the segment of ``seed`` unless one is given."""
        if segment is None and seed is not None:
            segment = self._segments.get(int(seed))
        return self._env.reset(seed=seed, segment=segment)

    def __getattr__(self, name: str) -> Any:
        return getattr(self._env, name)


def shares(
    bound: Mapping[str, Any], campaigns: Mapping[str, Iterable[TrialRecord]]
) -> dict[str, dict[str, Any]]:
    """Each controller's successes on the fruits the bound counts savable, and beyond it.

    Args:
        bound: :func:`~edgecut.sim.bound.success_bound`'s result (with ``lost_seeds``).
        campaigns: Each controller's records on the bound's fruits.

    Returns:
        Per controller ``{"successes", "savable", "beyond", "share"}``: ``savable`` its
        successes on fruits the bound counts savable, ``beyond`` those on fruits it calls
        lost (the bound's slack, measured), ``share`` = savable / bound (NaN at bound 0).
    """
    lost = {int(s) for seeds in bound["lost_seeds"].values() for s in seeds}
    out: dict[str, dict[str, Any]] = {}
    b = int(bound["bound"])
    for name, records in campaigns.items():
        won = [int(r.seed) for r in records if r.outcome == "success"]
        beyond = sum(s in lost for s in won)
        savable = len(won) - beyond
        out[name] = {
            "successes": len(won),
            "savable": savable,
            "beyond": beyond,
            "share": savable / b if b else math.nan,
        }
    return out


def later_shares(
    bound: Mapping[str, Any], campaigns: Mapping[str, Iterable[TrialRecord]], first: int = 1
) -> dict[str, dict[str, Any]]:
    """:func:`shares` over the segments from ``first`` on of each fruit (a fruit session).

    The bound of those segments is their count less those the bound calls lost; every
    controller's records are the same segments of the same fruits (paired).

    Returns:
        Per controller ``{"segments", "bound", "successes", "savable", "beyond", "share"}``.
    """
    lost = {int(s) for seeds in bound["lost_seeds"].values() for s in seeds}
    out: dict[str, dict[str, Any]] = {}
    for name, records in campaigns.items():
        later = [r for r in records if r.segment_index is not None and r.segment_index >= first]
        b = sum(int(r.seed) not in lost for r in later)
        won = [int(r.seed) for r in later if r.outcome == "success"]
        beyond = sum(s in lost for s in won)
        out[name] = {
            "segments": len(later),
            "bound": b,
            "successes": len(won),
            "savable": len(won) - beyond,
            "beyond": beyond,
            "share": (len(won) - beyond) / b if b else math.nan,
        }
    return out
