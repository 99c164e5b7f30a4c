"""The observation of one decision: what ``edgecut/Scoop-v0``'s agent and a policy see.

One source for both: :class:`edgecut.gym.ScoopEnv` returns :func:`observe`'s vector to its
agent, and :class:`edgecut.control.policy.PolicyController` hands the same vector to its
policy, so a policy trained through the environment runs as a controller on what it was
trained on (docs/gym.md lists the entries; docs/control.md the learned peer). Nothing here
imports Gymnasium or the simulator.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from edgecut.medium.dataset import N_SNAPSHOTS

__all__ = [
    "CONTACT_LIMIT",
    "EFFORT_MARGIN",
    "OBSERVATION_NAMES",
    "observation_bounds",
    "observe",
]

OBSERVATION_NAMES: tuple[str, ...] = (
    *(f"effort_{j}" for j in range(7)),
    "time_index",
    "phase",
    "offset_x",
    "offset_y",
    "offset_z",
    "direction_x",
    "direction_y",
    "direction_z",
    "contact",
    "belief",
)
"""The observation's entries, in order (docs/gym.md)."""

CONTACT_LIMIT = 200.0
"""|contact| (N) the observation holds; an estimate beyond it is clipped."""

EFFORT_MARGIN = 2.0
"""The observation's effort bounds: this many times each joint's effort limit."""


def observation_bounds(effort_limit: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """The observation's ``(low, high)`` (17,) from the arm's seven effort limits (N·m)."""
    limit = EFFORT_MARGIN * np.asarray(effort_limit, dtype=np.float64)
    low = np.concatenate([-limit, [0, 0], -np.ones(6), [-CONTACT_LIMIT, 0]])
    high = np.concatenate([limit, [N_SNAPSHOTS - 1, 1], np.ones(6), [CONTACT_LIMIT, 1]])
    return low, high


def observe(
    effort: npt.ArrayLike,
    time_index: int,
    phase: float,
    offset: np.ndarray,
    gain: float,
    direction: np.ndarray,
    contact: float,
    belief: float,
    low: np.ndarray,
    high: np.ndarray,
) -> np.ndarray:
    """The observation (17,) of one decision, clipped to ``[low, high]``.

    Args:
        effort: The seven joint efforts (N·m) the robot reports.
        time_index: The snapshot index 0..23.
        phase: The fraction of the nominal path done.
        offset: The correction in force (3,) (m); observed divided by ``gain``.
        gain: The schedule's gain ``g`` (m).
        direction: The schedule's unit direction (3,) at this decision.
        contact: The estimated external force along ``direction`` (N); a non-finite one
            is observed as 0.
        belief: The classifier's Pr(peel) (0.5 without a classifier).
        low: The lower bounds (17,), :func:`observation_bounds`.
        high: The upper bounds (17,).

    Returns:
        A new float64 array in the order of :data:`OBSERVATION_NAMES`.
    """
    obs = np.empty(len(OBSERVATION_NAMES))
    obs[:7] = effort
    obs[7] = time_index
    obs[8] = phase
    obs[9:12] = offset
    obs[9:12] /= gain
    obs[12:15] = direction
    obs[15] = contact if math.isfinite(contact) else 0.0
    obs[16] = belief
    np.minimum(obs, high, out=obs)
    return np.maximum(obs, low, out=obs)
