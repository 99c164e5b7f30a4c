"""What the yardsticks (``oracle_memory.py``, ``setpoint_memory.py``, ``wall_oracle.py``) share."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any


def floats(text: str, option: str, low: float, high: float) -> list[float]:
    """``text`` as comma-separated numbers in ``[low, high]``; ``SystemExit`` naming ``option``."""
    try:
        values = [float(v) for v in text.split(",") if v]
    except ValueError:
        raise SystemExit(f"{option}: expected comma-separated numbers; got {text!r}") from None
    if not values or not all(math.isfinite(v) and low <= v <= high for v in values):
        raise SystemExit(f"{option}: expected numbers in [{low}, {high}]; got {text!r}")
    return values


def require_run(run: Path) -> None:
    """Stop unless ``run`` is an ``edgecut ablation`` run with ``robust`` among its rows."""
    for name in ("ablation.json", "protocol/classifier.json", "store/robust"):
        if not (run / name).exists():
            raise SystemExit(f"--run {run}: no {name}; expected an edgecut ablation run")


def read_run(
    run: Path, fruits: int | None
) -> tuple[dict[str, Any], int, int, dict[tuple[int, int], str]]:
    """An ablation run's table, its K, the fruits to use and ``robust``'s stored outcomes.

    ``SystemExit`` for a run of one segment a fruit, or for more fruits than it has.
    """
    import json

    from edgecut.store.trials import TrialStore

    table = json.loads((run / "ablation.json").read_text())
    k = int(table["segments_per_fruit"])
    if k < 2:
        raise SystemExit(f"{run}: a run of one segment a fruit; expected a fruit session")
    n = int(table["trials"]) if fruits is None else int(fruits)
    if n > int(table["trials"]):
        raise SystemExit(f"--fruits {n}: the run has {table['trials']} fruits")
    stored = {
        (r.fruit_index, r.segment_index): r.outcome
        for r in TrialStore(run / "store" / "robust").records()
    }
    return table, k, n, stored


def against_robust(outcomes: list[str], base: Any, clusters: Any, k: int) -> dict[str, Any]:
    """A yardstick's outcomes against ``robust``'s stored successes on the same segments.

    ``outcomes`` and ``base`` (1.0 for a ``robust`` success) run segment by segment, fruit
    after fruit, ``k`` a fruit, and ``clusters`` names each one's fruit. The row: the
    outcome counts, the successes over all segments and over segments 2..k, and the
    clustered test over fruits (:func:`edgecut.clustered.clustered_paired`).
    """
    from collections import Counter

    import numpy as np

    from edgecut.clustered import clustered_paired

    ok = np.array([o == "success" for o in outcomes], dtype=float)
    later = np.asarray(clusters) * k != np.arange(len(outcomes))
    return {
        "outcomes": dict(Counter(outcomes)),
        "success": int(ok.sum()),
        "later_success": int(ok[later].sum()),
        "robust_later_success": int(np.asarray(base)[later].sum()),
        "versus_robust": clustered_paired(np.asarray(base, dtype=float), ok, clusters),
    }


def versus_text(vs: dict[str, Any]) -> str:
    """The clustered test's line: discordant pairs, p and the difference with its interval."""
    lo, hi = vs["difference_ci"]
    return (
        f"against robust b / c {vs['b']} / {vs['c']}, clustered p = {vs['p']:.2g}, "
        f"{100 * vs['difference']:+.1f} ({100 * lo:+.1f} to {100 * hi:+.1f}) pts"
    )
