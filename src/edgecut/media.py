"""The media a blade can be in, by integer code: the ground truth's shared vocabulary.

The simulator's ground truth, the trial records and the classifier's evaluation all name
a medium by the same code: 0 air, 1 pulp, 2 peel.
"""

from __future__ import annotations

__all__ = ["AIR", "PULP", "PEEL", "MEDIUM_NAMES"]

AIR, PULP, PEEL = 0, 1, 2
MEDIUM_NAMES = ("air", "pulp", "peel")
"""Medium names by integer code."""
