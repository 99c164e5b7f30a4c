"""The embedded simulator: PR2 right arm, paring knife and half grapefruit in MuJoCo.

- :class:`CuttingEnv`: the world, a :class:`~edgecut.robot.Robot` with ground truth.
- :class:`AirArm`: any other arm (a URDF's) alone in the air, for dry runs (no fruit).
- :class:`FruitSampler`, :class:`Fruit`: the half grapefruit drawn per trial.
- :class:`TissueModel`: the force law of the fruit on the blade (pure numpy).
- :func:`scripted_demonstration`, :func:`load_demonstration_csv`: demonstrations.
- :mod:`edgecut.sim.bound`: the fruits no correction within the gain can save (an upper
  bound on any controller's success).
"""

from __future__ import annotations

from edgecut.robot.knife import PARING_KNIFE, Knife
from edgecut.sim.air import AirArm, AirOutcome
from edgecut.sim.demonstrator import (
    Demonstration,
    load_demonstration_csv,
    scripted_demonstration,
)
from edgecut.sim.env import CuttingEnv
from edgecut.sim.fruit import Fruit, FruitSampler, MediumProperties
from edgecut.sim.outcome import GroundTruth, Outcome
from edgecut.sim.tissue import TissueModel, TissueSample
from edgecut.sim.world import build_world_spec

__all__ = [
    "PARING_KNIFE",
    "AirArm",
    "AirOutcome",
    "CuttingEnv",
    "Demonstration",
    "Fruit",
    "FruitSampler",
    "GroundTruth",
    "Knife",
    "MediumProperties",
    "Outcome",
    "TissueModel",
    "TissueSample",
    "build_world_spec",
    "load_demonstration_csv",
    "scripted_demonstration",
]
