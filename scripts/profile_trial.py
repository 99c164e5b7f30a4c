"""Whole open-loop trials of the paper's scenario, for a profiler to look at.

Usage::

    python -m cProfile -s tottime scripts/profile_trial.py [--trials 5] [--physics compiled]

Builds the world, fits the nominal DMP to the demonstration, runs one untimed trial (the
compiled world loads its Numba cache then), then ``--trials`` trials of whole paths
(``on_failure = "continue"``), and prints the CPU time per trial.
"""

from __future__ import annotations

import argparse
import time

from edgecut.dmp import CartesianDMP
from edgecut.sim import CuttingEnv
from edgecut.trial import run_trial


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=5)
    ap.add_argument("--physics", choices=("compiled", "python"), default="compiled")
    args = ap.parse_args()
    scenario = CuttingEnv().scenario.model_copy(update={"on_failure": "continue"})
    env = CuttingEnv(scenario, physics=args.physics)
    demo = env.demonstration()
    dmp = CartesianDMP(**scenario.nominal.model_dump()).fit(demo.t, demo.poses)
    run_trial(env, dmp, seed=0)
    t0 = time.process_time()
    ticks = 0
    for seed in range(1, args.trials + 1):
        ticks += run_trial(env, dmp, seed=seed).n_ticks
    cpu = time.process_time() - t0
    print(
        f"{args.trials} trials ({args.physics}): {cpu / args.trials:.3f} s CPU per trial, "
        f"{cpu / ticks * 1e6:.0f} µs per control tick"
    )


if __name__ == "__main__":
    main()
