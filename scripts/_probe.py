"""Shared by the probe scripts: a classifier that reads the efforts while an offset is imposed."""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any

import numpy as np

from edgecut.campaign import TrialSpec
from edgecut.config import Scenario, load_scenario
from edgecut.control import scenario_radial
from edgecut.dmp import CartesianDMP
from edgecut.medium import MediumClassifier
from edgecut.sim import CuttingEnv

UP = np.array([0.0, 0.0, 1.0])


class ImposedOffset:
    """An offset along the paper's schedule chosen per segment, not from the belief.

    The classifier reads the efforts at every call (the belief it would have had is kept in
    :attr:`beliefs`) but does not act: ``offset_of(time_index)`` is the offset (m, +: away
    from the peel) along the paper's direction, toward the centre then up.
    """

    def __init__(
        self,
        classifier: MediumClassifier,
        toward_center: np.ndarray,
        offset_of: Callable[[int], float],
    ) -> None:
        self.clf = classifier
        self.toward_center = toward_center
        self.offset_of = offset_of
        self.beliefs: list[float] = []

    def reset(self) -> None:
        """Forget the last trial's beliefs."""
        self.beliefs = []

    def correct(self, time_index: int, phase: float, state: Any, nominal: Any) -> Any:
        """The imposed offset, and the belief the classifier reads from the efforts."""
        p = self.clf.proba_one(state.effort, time_index)
        self.beliefs.append(p)
        d = self.toward_center if phase < 0.5 else UP
        return self.offset_of(time_index) * d, p


def world_setup(
    config: str | None, **overrides: Any
) -> tuple[Scenario, CuttingEnv, CartesianDMP, np.ndarray]:
    """The scenario, its simulator, the DMP fitted to its demonstration, the centre's way."""
    scenario = load_scenario(config, **overrides)
    env = CuttingEnv(scenario)
    dmp = CartesianDMP.from_dict(TrialSpec.from_scenario(scenario).dmp_dict)
    return scenario, env, dmp, -scenario_radial(scenario)


def probe_setup(
    classifier: str, config: str | None
) -> tuple[MediumClassifier, CuttingEnv, CartesianDMP, np.ndarray]:
    """The classifier, a simulator that runs every path to its end, the DMP, the centre's way."""
    _, env, dmp, toward = world_setup(config, on_failure="continue")
    return MediumClassifier.load(classifier), env, dmp, toward


@functools.cache
def cached_world_setup(config: str | None) -> tuple[Scenario, CuttingEnv, CartesianDMP, np.ndarray]:
    """:func:`world_setup`, built once per process (for scripts that run trials in workers)."""
    return world_setup(config)
