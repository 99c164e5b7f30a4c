"""edgecut: cut along an unseen boundary between two soft media, sensing it from joint efforts.

The method of Straižys, Burke and Ramamoorthy (grapefruit scooping with a PR2 arm): a
Dynamic Movement Primitive gives the nominal knife path, a logistic-regression classifier
turns the arm's joint efforts into Pr(peel), and the correction
``y'_t = y_t + K_t (Pr(peel, t) - 0.5)`` keeps the knife on the boundary.

The flat API below covers the whole method; the simulator lives in :mod:`edgecut.sim`,
the trial store in :mod:`edgecut.store`, the report in :mod:`edgecut.report`.
"""

from __future__ import annotations

from edgecut._version import __version__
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
