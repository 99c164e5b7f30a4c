"""Time the paper's whole protocol (221 trials plus training) and each of its stages.

Runs :func:`edgecut.protocol.reproduce` on the paper scenario into a temporary folder
(trial stores written as in ``edgecut reproduce``), with or without the report, and prints
the wall time of every stage: fitting the DMP, the 10 nominal trials, the 111 dataset
trials, the classifier's Table I protocol, the 50 closed-loop trials, and the report.
Goal: the protocol in under 60 s wall on 2 cores.

Usage:
    python benchmarks/bench_reproduce.py [--workers 2] [--report] [--repeat 1]
"""

from __future__ import annotations

import argparse
import tempfile
import time

from edgecut.protocol import reproduce
from edgecut.report import write_reproduce_report


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--report", action="store_true", help="also write the report")
    ap.add_argument("--repeat", type=int, default=1)
    args = ap.parse_args()
    walls = []
    for k in range(args.repeat):
        with tempfile.TemporaryDirectory() as out:
            t0 = time.perf_counter()
            result = reproduce(out=out, workers=args.workers, progress=False)
            if args.report:
                write_reproduce_report(result, render=False)
            wall = time.perf_counter() - t0
        walls.append(wall)
        stage_s = result.results["stages_s"]
        stages = ("nominal", "dataset", "closed_loop", "improved")
        trials = sum(result.results[s]["trials"] for s in stages if s in result.results)
        print(f"run {k + 1}: {trials} trials, {args.workers} workers, wall {wall:.1f} s")
        for name, seconds in stage_s.items():
            print(f"  {name:<12} {seconds:6.2f} s")
    walls.sort()
    median = walls[len(walls) // 2]
    print(f"median wall {median:.1f} s; goal < 60 s: {'met' if median < 60 else 'not met'}")


if __name__ == "__main__":
    main()
