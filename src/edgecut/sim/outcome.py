"""What the simulator knows and a controller must not: ground truth and a trial's outcome.

:class:`GroundTruth` is the blade against the fruit per tick, :class:`Outcome` how a trial
ended (:class:`~edgecut.sim.env.CuttingEnv` decides it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

__all__ = ["GroundTruth", "Outcome", "OutcomeKind"]

OutcomeKind = Literal["success", "stuck_in_peel", "segment_torn", "aborted"]


@dataclass(frozen=True)
class GroundTruth:
    """What the simulator knows and a controller must not: the blade against the fruit.

    Attributes:
        medium: Medium of the edge at the end of the tick ("air", "pulp", "peel"): "peel" if
            any part of the edge is in the peel.
        peel_depth: Deepest peel penetration of the edge during the tick (m, >= 0).
        pulp_margin: Distance of the edge's middle inside the boundary at the tick's end (m).
        peel_fraction: Fraction of the edge in the peel at the tick's end.
        force: (3,) tissue force on the blade at the tick's end, root frame (N).
        max_force: Largest tissue force magnitude during the tick (N).
        edge_position: (3,) middle of the edge (m).
        edge_depth: Signed distance (m) to the boundary of the edge sample nearest the peel
            at the tick's end: positive inside the peel, negative inside the pulp.
    """

    medium: str
    peel_depth: float
    pulp_margin: float
    peel_fraction: float
    force: np.ndarray
    max_force: float
    edge_position: np.ndarray
    edge_depth: float = math.nan


@dataclass(frozen=True)
class Outcome:
    """How a trial ended.

    Attributes:
        kind: ``success``, ``stuck_in_peel``, ``segment_torn`` or ``aborted``.
        time: Time of the decisive event (s since reset).
        reason: One sentence with the numbers that decided it.
    """

    kind: OutcomeKind
    time: float
    reason: str

    @property
    def success(self) -> bool:
        """Whether the segment came out intact."""
        return self.kind == "success"
