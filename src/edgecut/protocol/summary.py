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

from edgecut.stats import mcnemar_exact, wilson_interval
from edgecut.trial import TrialRecord

__all__ = ["outcome_summary", "mcnemar_paired", "summary_line", "jsonable"]


def outcome_summary(records: Sequence[TrialRecord]) -> dict[str, Any]:
    """Trials, successes, rate, Wilson 95 % interval and failures by mode."""
    n = len(records)
    counts = Counter(r.outcome for r in records)
    k = counts.get("success", 0)
    lo, hi = wilson_interval(k, n)
    failures = {m: counts.get(m, 0) for m in ("stuck_in_peel", "segment_torn", "aborted")}
    early = sum(1 for r in records if not r.success and r.outcome_time < 1.0)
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
