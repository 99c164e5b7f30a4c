"""edgecut: cut along an unseen boundary between two soft media, sensing it from joint efforts.

The method of Straižys, Burke and Ramamoorthy (grapefruit scooping with a PR2 arm): a
Dynamic Movement Primitive gives the nominal knife path, a logistic-regression classifier
turns the arm's joint efforts into Pr(peel), and the correction
``y'_t = y_t + K_t (Pr(peel, t) - 0.5)`` keeps the knife on the boundary.

The flat API below covers the whole method; the simulator lives in :mod:`edgecut.sim`,
the trial store in :mod:`edgecut.store`, the report in :mod:`edgecut.report`.

The names are imported on first use (PEP 562), so that ``import edgecut.cli`` or a worker
process unpickling one function does not pay for scikit-learn, MuJoCo and Numba until it
needs them; ``from edgecut import X`` and ``edgecut.X`` work as with eager imports.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from edgecut._version import __version__
from edgecut.exceptions import (
    ConfigError,
    EdgecutError,
    InvalidValueError,
    ModelFileError,
    NotFittedError,
    ShapeError,
    SimulationDiverged,
    StateError,
    UnknownNameError,
)

if TYPE_CHECKING:
    from edgecut.campaign import TrialSpec, run_campaign, trial_seed
    from edgecut.config import Scenario, load_scenario
    from edgecut.control import (
        ConstantSchedule,
        GainSchedule,
        SideNormalSchedule,
        TwoPhaseSchedule,
        UncertaintyFeedback,
    )
    from edgecut.dmp import DMP, CartesianDMP, Trajectory
    from edgecut.medium import (
        HMMFilter,
        LogOddsFilter,
        MediumClassifier,
        SnapshotDataset,
        paper_protocol,
    )
    from edgecut.protocol import reproduce
    from edgecut.robot import ArmModel, Pose, Robot, RobotState, pr2_right_arm
    from edgecut.trial import TrialRecord, run_trial

_LAZY: dict[str, str] = {
    "TrialSpec": "edgecut.campaign",
    "run_campaign": "edgecut.campaign",
    "trial_seed": "edgecut.campaign",
    "Scenario": "edgecut.config",
    "load_scenario": "edgecut.config",
    "ConstantSchedule": "edgecut.control",
    "GainSchedule": "edgecut.control",
    "SideNormalSchedule": "edgecut.control",
    "TwoPhaseSchedule": "edgecut.control",
    "UncertaintyFeedback": "edgecut.control",
    "DMP": "edgecut.dmp",
    "CartesianDMP": "edgecut.dmp",
    "Trajectory": "edgecut.dmp",
    "HMMFilter": "edgecut.medium",
    "LogOddsFilter": "edgecut.medium",
    "MediumClassifier": "edgecut.medium",
    "SnapshotDataset": "edgecut.medium",
    "paper_protocol": "edgecut.medium",
    "reproduce": "edgecut.protocol",
    "ArmModel": "edgecut.robot",
    "Pose": "edgecut.robot",
    "Robot": "edgecut.robot",
    "RobotState": "edgecut.robot",
    "pr2_right_arm": "edgecut.robot",
    "TrialRecord": "edgecut.trial",
    "run_trial": "edgecut.trial",
}
"""Each lazily imported name of the flat API and the module that defines it."""


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'edgecut' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value  # later lookups skip this function
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))


__all__ = [
    "DMP",
    "ArmModel",
    "CartesianDMP",
    "ConfigError",
    "ConstantSchedule",
    "EdgecutError",
    "GainSchedule",
    "HMMFilter",
    "InvalidValueError",
    "LogOddsFilter",
    "MediumClassifier",
    "ModelFileError",
    "NotFittedError",
    "Pose",
    "Robot",
    "RobotState",
    "Scenario",
    "ShapeError",
    "SideNormalSchedule",
    "SimulationDiverged",
    "SnapshotDataset",
    "StateError",
    "Trajectory",
    "TrialRecord",
    "TrialSpec",
    "TwoPhaseSchedule",
    "UncertaintyFeedback",
    "UnknownNameError",
    "__version__",
    "load_scenario",
    "paper_protocol",
    "pr2_right_arm",
    "reproduce",
    "run_campaign",
    "run_trial",
    "trial_seed",
]
