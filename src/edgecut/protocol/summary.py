"""Summaries of trial records: success counts with Wilson intervals, paired McNemar tests.

What the protocol writes into ``results.json`` and prints per stage; the report reads them
back from there.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Sequence
from typing import Any

import numpy as np

from edgecut.clustered import cluster_bootstrap_rate, clustered_paired
from edgecut.exceptions import InvalidValueError
from edgecut.stats import mcnemar_exact, wilson_interval
from edgecut.trial import TrialRecord, is_early_failure

__all__ = [
    "outcome_summary",
    "mcnemar_paired",
    "clustered_rate",
    "clustered_records",
    "summary_line",
    "jsonable",
]


def outcome_summary(records: Sequence[TrialRecord]) -> dict[str, Any]:
    """Trials, successes, rate, Wilson 95 % interval and failures by mode."""
    n = len(records)
    counts = Counter(r.outcome for r in records)
    k = counts.get("success", 0)
    lo, hi = wilson_interval(k, n)
    failures = {m: counts.get(m, 0) for m in ("stuck_in_peel", "segment_torn", "aborted")}
    early = sum(1 for r in records if is_early_failure(r))
    return {
        "trials": n,
        "success": k,
        "success_rate": k / n if n else math.nan,
        "ci95": [lo, hi],
        "failures": failures,
        "early_failures": early,
    }


def mcnemar_paired(first: Sequence[TrialRecord], second: Sequence[TrialRecord]) -> dict[str, Any]:
    """McNemar's exact test on trials paired by position (same seeds).

    ``b``: the first failed and the second succeeded; ``c``: the reverse.
    """
    a = [r.success for r in first]
    b = [r.success for r in second]
    gained = sum(1 for x, y in zip(a, b, strict=True) if y and not x)
    lost = sum(1 for x, y in zip(a, b, strict=True) if x and not y)
    return {"b": gained, "c": lost, "p": mcnemar_exact(gained, lost)}


def clustered_records(
    first: Sequence[TrialRecord], second: Sequence[TrialRecord], seed: int = 0
) -> dict[str, Any]:
    """:func:`edgecut.clustered.clustered_paired` on trials paired by position, by fruit.

    The trials are segments of shared fruits (a fruit session): each record's
    ``fruit_index`` is its cluster.

    Raises:
        InvalidValueError: If a record has no fruit index (not a fruit session's) or the
            pairs are of different fruits.
    """
    fruits = [r.fruit_index for r in first]
    if any(f is None for f in fruits):
        raise InvalidValueError(
            "clustered comparisons need fruit-session trials (each with a fruit_index); "
            "these have none: run them with segments_per_fruit > 1"
        )
    if fruits != [r.fruit_index for r in second]:
        raise InvalidValueError(
            "the paired trials are not of the same fruits, position by position"
        )
    a = np.array([r.success for r in first], dtype=bool)
    b = np.array([r.success for r in second], dtype=bool)
    return clustered_paired(a, b, np.asarray(fruits, dtype=np.int64), seed=seed)


def clustered_rate(records: Sequence[TrialRecord], seed: int = 0) -> dict[str, Any]:
    """A fruit session's success rate with its fruit-bootstrap 95 % interval."""
    fruits = [r.fruit_index for r in records]
    if not records or any(f is None for f in fruits):
        raise InvalidValueError(
            "a clustered rate needs fruit-session trials (each with a fruit_index)"
        )
    success = np.array([r.success for r in records], dtype=bool)
    rate, lo, hi = cluster_bootstrap_rate(success, np.asarray(fruits, dtype=np.int64), seed=seed)
    return {"success_rate": rate, "ci95": [lo, hi], "fruits": len(set(fruits))}


def segment_rates(records: Sequence[TrialRecord]) -> list[dict[str, Any]]:
    """A fruit session's success rate by the segment's index within its fruit.

    Each index holds one trial per fruit, so its trials are of different fruits and the
    Wilson interval applies. What a controller learns from a fruit's earlier segments shows
    as a rate that rises with the index.

    Raises:
        InvalidValueError: If a record has no segment index (not a fruit session's).
    """
    from edgecut.stats import wilson_interval

    index = [r.segment_index for r in records]
    if not records or any(k is None for k in index):
        raise InvalidValueError(
            "rates by segment need fruit-session trials (each with a segment_index)"
        )
    out = []
    for k in sorted({int(i) for i in index if i is not None}):
        wins = sum(1 for r, i in zip(records, index, strict=True) if i == k and r.success)
        n = sum(1 for i in index if i == k)
        lo, hi = wilson_interval(wins, n)
        out.append({"segment": k, "success": wins, "trials": n, "ci95": [lo, hi]})
    return out


def summary_line(name: str, records: Sequence[TrialRecord]) -> str:
    """One line of a stage's outcome: successes, interval, failures by mode."""
    s = outcome_summary(records)
    lo, hi = s["ci95"]
    f = s["failures"]
    return (
        f"{name}: {s['success']} / {s['trials']} succeeded ({s['success_rate']:.0%}, "
        f"95 % CI {lo:.0%}-{hi:.0%}); stuck in peel {f['stuck_in_peel']}, "
        f"segment torn {f['segment_torn']}, aborted {f['aborted']}"
    )


def jsonable(value: Any) -> Any:
    """``value`` with numpy scalars and arrays as Python ones and non-finite floats as ``None``."""
    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, (np.floating, float)):
        v = float(value)
        return v if math.isfinite(v) else None
    if isinstance(value, np.ndarray):
        return jsonable(value.tolist())
    return value
