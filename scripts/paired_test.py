"""McNemar's exact test between two rows of an ablation: any two stores of the same fruits.

``edgecut ablation`` tests each controller against open loop and against the paper's; this
script tests any two of its rows (``OUT/store/<name>``), or any two stores of trials on the
same seeds: it pairs the trials by trial seed (refusing stores whose seeds differ), counts
``b`` (the first failed, the second succeeded) and ``c`` (the reverse) and prints McNemar's
exact two-sided p (:func:`edgecut.stats.mcnemar_exact`), each store's successes and torn
segments. For trials that share fruits (``--segments-per-fruit K`` > 1) use the clustered
test the ablation prints instead (docs/statistics.md).

Usage::

    python scripts/paired_test.py OUT/store/robust OUT/store/ars
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from edgecut.stats import mcnemar_exact
from edgecut.store import TrialStore


def main() -> None:
    """Print the paired test of ``FIRST`` against ``SECOND``."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("first", type=Path)
    parser.add_argument("second", type=Path)
    args = parser.parse_args()
    rows = []
    for path in (args.first, args.second):
        store = TrialStore(path, mode="r")
        rows.append({r.seed: r for r in store.records()})
    if set(rows[0]) != set(rows[1]):
        sys.exit(f"error: {args.first} and {args.second} do not hold the same trial seeds")
    seeds = sorted(rows[0])
    a = [rows[0][s].success for s in seeds]
    b = [rows[1][s].success for s in seeds]
    gained = sum(1 for x, y in zip(a, b, strict=True) if y and not x)
    lost = sum(1 for x, y in zip(a, b, strict=True) if x and not y)
    for path, row in zip((args.first, args.second), rows, strict=True):
        torn = sum(r.outcome == "segment_torn" for r in row.values())
        wins = sum(r.success for r in row.values())
        print(f"{path}: {wins} of {len(row)} successes, {torn} torn")
    print(
        f"paired on {len(seeds)} fruits: b = {gained} (only the second succeeded), "
        f"c = {lost} (only the first), McNemar's exact p = {mcnemar_exact(gained, lost):.3g}"
    )


if __name__ == "__main__":
    main()
