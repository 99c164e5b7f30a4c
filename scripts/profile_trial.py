"""Whole open-loop trials of the paper's scenario, for a profiler to look at.

Usage::

    python scripts/profile_trial.py [--trials 5] [--physics compiled] [--top 20]

Builds the world, fits the nominal DMP to the demonstration, runs one untimed trial (the
compiled world loads its Numba cache then), then ``--trials`` trials of whole paths
(``on_failure = "continue"``) under ``cProfile``, and prints the CPU time per trial and
the profile's top entries by own time (imports and set-up left out).
"""

from __future__ import annotations

import argparse
import cProfile
import io
import pstats
import time

from edgecut.dmp import CartesianDMP
from edgecut.sim import CuttingEnv
from edgecut.trial import run_trial


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=5)
    ap.add_argument("--physics", choices=("compiled", "python"), default="compiled")
    ap.add_argument("--top", type=int, default=20)
    args = ap.parse_args()
    scenario = CuttingEnv().scenario.model_copy(update={"on_failure": "continue"})
    env = CuttingEnv(scenario, physics=args.physics)
    demo = env.demonstration()
    dmp = CartesianDMP(**scenario.nominal.model_dump()).fit(demo.t, demo.poses)
    run_trial(env, dmp, seed=0)
    profiler = cProfile.Profile()
    t0 = time.process_time()
    ticks = 0
    profiler.enable()
    for seed in range(1, args.trials + 1):
        ticks += run_trial(env, dmp, seed=seed).n_ticks
    profiler.disable()
    cpu = time.process_time() - t0
    print(
        f"{args.trials} trials ({args.physics}): {cpu / args.trials:.3f} s CPU per trial, "
        f"{cpu / ticks * 1e6:.0f} µs per control tick (under the profiler)"
    )
    out = io.StringIO()
    pstats.Stats(profiler, stream=out).strip_dirs().sort_stats("tottime").print_stats(args.top)
    print(out.getvalue())


if __name__ == "__main__":
    main()
