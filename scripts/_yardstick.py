"""What the memory yardsticks (``oracle_memory.py``, ``setpoint_memory.py``) share."""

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
