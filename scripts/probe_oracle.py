"""Is it the sensor or the mechanics? The paper's law fed a perfect belief.

The paper's correction ``Δ = 2 g (Pr(peel) - 0.5) d`` can fail for two reasons: the
classifier's belief does not follow the blade, or the blade does not respond to the
correction as a real one would (it gets into the peel from the side, cannot come back out,
...). This script separates the two. It runs open loop and the paper's law on the same
fruits, the law fed not by a classifier but by the simulator's ground truth: a smooth
oracle ``Pr(peel) = sigmoid((s - s0) / w)`` of ``s``, the signed distance to the boundary of
the edge sample nearest the peel (``GroundTruth.edge_depth``: positive in the peel). If
even the oracle does not beat the open loop, the simulator's mechanics (or the law) are the
limit, not the classifier.

Usage:
    python scripts/probe_oracle.py [--trials 60] [--width 0.002] [--center -0.001]
        [--gain 0.01] [--mode paper|continuous] [--config FILE] [--workers 2]
"""

from __future__ import annotations

import argparse
import math
from collections import Counter
from typing import Any

import numpy as np
from _probe import cached_world_setup
from joblib import Parallel, delayed

from edgecut.campaign import trial_seed
from edgecut.control import TwoPhaseSchedule
from edgecut.sim import CuttingEnv
from edgecut.stats import mcnemar_exact
from edgecut.trial import run_trial


class OracleBelief:
    """The paper's law on a ground-truth belief (a simulator-only controller)."""

    def __init__(self, env: CuttingEnv, schedule: TwoPhaseSchedule, width: float, center: float):
        self.env, self.schedule = env, schedule
        self.width, self.center = width, center

    def reset(self) -> None:
        """Nothing to forget."""

    def correct(self, time_index: int, phase: float, state: Any, nominal: Any) -> Any:
        """``2 g (p - 0.5) d(phase)`` with ``p`` from the edge's true distance to the peel."""
        s = self.env.truth.edge_depth
        p = 1.0 / (1.0 + math.exp(-(s - self.center) / self.width))
        d = self.schedule.direction(phase)
        return 2.0 * self.schedule.gain * (p - 0.5) * d, p


def _pair(config: str | None, args: argparse.Namespace, i: int) -> tuple[str, str]:
    scenario, env, dmp, toward = cached_world_setup(config)  # once per worker
    schedule = TwoPhaseSchedule.paper(toward, gain=args.gain)
    seed = trial_seed(scenario.seed + 7919, i)
    open_loop = run_trial(env, dmp, seed=seed)
    oracle = OracleBelief(env, schedule, args.width, args.center)
    closed = run_trial(env, dmp, oracle, seed=seed, mode=args.mode)
    return open_loop.outcome, closed.outcome


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=60)
    ap.add_argument("--width", type=float, default=0.002, help="w (m) of the oracle sigmoid.")
    ap.add_argument("--center", type=float, default=-0.001, help="s0 (m): where Pr(peel) = 0.5.")
    ap.add_argument("--gain", type=float, default=0.01, help="The law's gain g (m).")
    ap.add_argument("--mode", default="paper", choices=("paper", "continuous"))
    ap.add_argument("--config", default=None)
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    res = Parallel(n_jobs=args.workers)(
        delayed(_pair)(args.config, args, i) for i in range(args.trials)
    )
    a = np.array([o == "success" for o, _ in res])
    b = np.array([c == "success" for _, c in res])
    n_b, n_c = int((b & ~a).sum()), int((a & ~b).sum())
    print(
        f"{args.trials} paired fruits: open loop {int(a.sum())} succeeded "
        f"({dict(Counter(o for o, _ in res))}); the paper's law on the oracle belief "
        f"(w {args.width * 1e3:.1f} mm, s0 {args.center * 1e3:+.1f} mm, {args.mode}) "
        f"{int(b.sum())} ({dict(Counter(c for _, c in res))}); "
        f"McNemar b/c {n_b}/{n_c}, p = {mcnemar_exact(n_b, n_c):.3g}"
    )


if __name__ == "__main__":
    main()
