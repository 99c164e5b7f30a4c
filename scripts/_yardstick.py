"""What the memory yardsticks (``oracle_memory.py``, ``setpoint_memory.py``) share."""

from __future__ import annotations

import math
from pathlib import Path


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
