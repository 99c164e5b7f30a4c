"""Test factories: a random TrialRecord (no simulator), the tests' arc DMP, a toy classifier."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from edgecut.store import equal_time_snapshot_ticks
from edgecut.trial import TrialRecord


def random_record(
    n: int = 30,
    seed: int = 0,
    *,
    nj: int = 7,
    label: str = "pulp",
    truth: Callable[[np.random.Generator], dict[str, Any]] | None = None,
    **fields: Any,
) -> TrialRecord:
    """A record of ``n`` ticks of random numbers, NaN in the open-loop belief.

    Args:
        n: Ticks (0.01 s apart).
        seed: The record's seed, and the random numbers'.
        nj: Joints.
        label: The trial's label.
        truth: Draws the ground truth from the record's generator, after the rest
            (``None``: none).
        **fields: Other fields of the record (``events``, ``config_hash``, ...).
    """
    rng = np.random.default_rng(seed)
    t = np.arange(n) * 0.01
    ticks = equal_time_snapshot_ticks(t)
    effort = rng.standard_normal((n, nj))
    arrays = {
        "q": rng.standard_normal((n, nj)),
        "dq": rng.standard_normal((n, nj)),
        "q_target": rng.standard_normal((n, nj)),
        "nominal": rng.standard_normal((n, 7)),
        "commanded": rng.standard_normal((n, 7)),
        "tool": rng.standard_normal((n, 7)),
        "offset": rng.standard_normal((n, 3)),
    }
    record: dict[str, Any] = {
        "seed": seed,
        "mode": "paper",
        "controller": "open_loop",
        "t": t,
        "effort": effort,
        **arrays,
        "belief": np.full(n, np.nan),
        "snapshot_ticks": ticks,
        "snapshots": effort[ticks],
        "outcome": "success",
        "outcome_time": float(t[-1]),
        "reason": "synthetic",
        "label": label,
        "truth": {} if truth is None else truth(rng),
    }
    record.update(fields)
    return TrialRecord(**record)


def arc_dmp(arm: Any) -> Any:
    """A 3 s arc from an arm's start posture: 5 cm out, 10 cm across, 2 cm down."""
    from edgecut.dmp import CartesianDMP

    start = arm.fk(arm.posture)
    t = np.linspace(0.0, 3.0, 301)
    s = np.sin(t / 3.0 * np.pi)
    poses = np.zeros((t.size, 7))
    poses[:, :3] = start.position + np.stack([0.05 * s, 0.10 * t / 3.0, -0.02 * s], axis=1)
    poses[:, 3:] = start.quaternion
    return CartesianDMP(20, scaling="robust").fit(t, poses)


def toy_classifier(cls: Any = None) -> Any:
    """A classifier fitted to random efforts, peel shifted by 0.8 (480 rows, 24 time indices)."""
    from edgecut.medium import MediumClassifier

    rng = np.random.default_rng(0)
    y = np.where(rng.random(480) < 0.5, "peel", "pulp")
    efforts = rng.normal(0.0, 1.0, (480, 7)) + (y == "peel")[:, None] * 0.8
    model = (MediumClassifier if cls is None else cls)()
    return model.fit(np.column_stack([efforts, np.tile(np.arange(24), 20)]), y)
