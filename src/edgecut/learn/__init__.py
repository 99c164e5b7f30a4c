"""Learning a controller: augmented random search through ``edgecut/Scoop-v0``.

- :mod:`~edgecut.learn.ars`: :class:`AugmentedRandomSearch` (Mania, Guy & Recht 2018), ask
  and tell on any episodic objective, and :class:`RunningStats`, in numpy alone;
- :mod:`~edgecut.learn.scoop`: :func:`train_policy`, a
  :class:`~edgecut.control.LinearPolicy` trained through the Gymnasium environment on the
  worlds of an ensemble (``edgecut learn``; docs/control.md).

Importing this package loads neither Gymnasium nor torch; :func:`train_policy` needs
Gymnasium (``pip install "edgecut[gym]"``).
"""

from __future__ import annotations

from edgecut.learn.ars import AugmentedRandomSearch, RunningStats
from edgecut.learn.scoop import (
    LearnSettings,
    LearnWorld,
    TrainResult,
    prepare_worlds,
    train_policy,
)

__all__ = [
    "AugmentedRandomSearch",
    "LearnSettings",
    "LearnWorld",
    "RunningStats",
    "TrainResult",
    "prepare_worlds",
    "train_policy",
]
