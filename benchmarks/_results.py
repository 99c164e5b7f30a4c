"""Saving a benchmark's medians as JSON and comparing them with a saved run (--save, --compare)."""

from __future__ import annotations

import json
from pathlib import Path


def save_and_compare(results: dict[str, float], save: Path | None, compare: Path | None) -> None:
    """Write ``results`` to ``save`` and print each value's ratio to ``compare``'s, if given."""
    if save:
        save.write_text(json.dumps(results, indent=2) + "\n", encoding="utf-8")
        print(f"saved to {save}")
    if compare:
        old = json.loads(compare.read_text(encoding="utf-8"))
        for key, value in results.items():
            if key in old and old[key]:
                print(f"  {key:<20} {value:10.3f} vs {old[key]:10.3f}  ({value / old[key]:.2f}x)")
