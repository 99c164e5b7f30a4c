"""Scenario configuration: the fruit distributions, tissue, sensor, physics and seeds.

A scenario is a TOML file validated with pydantic: its schema is
:mod:`edgecut.config.schema` (every field with its unit and a default taken from
``configs/paper.toml``'s sources; an unknown key is an error that names it, and so is a
value out of range), its files :mod:`edgecut.config.files` (``extends`` chains, the shipped
scenarios).

Example:
    >>> from edgecut.config import Scenario
    >>> scenario = Scenario.default()
    >>> round(scenario.fruit.radius.mean, 4)  # the sourced world's posterior median (m)
    0.0608
"""

from edgecut.config.files import (
    config_dir,
    default_config_path,
    load_scenario,
    scenario_from_dict,
)
from edgecut.config.schema import (
    ControlConfig,
    DemonstrationConfig,
    FruitConfig,
    LogNormal,
    MediumConfig,
    NominalConfig,
    Normal,
    OutcomeConfig,
    PhysicsConfig,
    Scenario,
    SensorConfig,
    TissueConfig,
    with_segments_per_fruit,
)

__all__ = [
    "ControlConfig",
    "DemonstrationConfig",
    "FruitConfig",
    "LogNormal",
    "MediumConfig",
    "NominalConfig",
    "Normal",
    "OutcomeConfig",
    "PhysicsConfig",
    "Scenario",
    "SensorConfig",
    "TissueConfig",
    "config_dir",
    "default_config_path",
    "load_scenario",
    "scenario_from_dict",
    "with_segments_per_fruit",
]
