"""The correction of the paper and the controllers built on it.

- :mod:`~edgecut.control.schedules`: the gain schedules :math:`K_t = 2 g d(t)`;
- :mod:`~edgecut.control.feedback`: :class:`UncertaintyFeedback`, the correction law with
  its safety limits and the contact-aware belief;
- :mod:`~edgecut.control.pi`: :class:`PIGains`, the asymmetric PI law on the belief;
- :mod:`~edgecut.control.recovery`: :class:`PathRecovery`, backing the path off when caught;
- :mod:`~edgecut.control.memory`, :mod:`~edgecut.control.probe`: a fruit's segments
  remembered (``memory``), deliberate touches of the flat (``probe``);
- :mod:`~edgecut.control.force`: the external force on the tool from the efforts;
- :mod:`~edgecut.control.observation`: the observation ``edgecut/Scoop-v0`` and a policy see;
- :mod:`~edgecut.control.policy`: :class:`LinearPolicy`, a learned policy and its file;
- :mod:`~edgecut.control.learned`: :class:`PolicyController`, a policy as a controller;
- :mod:`~edgecut.control.registry`: the named controllers (``--controller``).

Nothing here reads the simulator's ground truth: the same controllers run beside a real arm.
"""

from __future__ import annotations

from edgecut.control.feedback import BeliefFilterLike, BeliefModel, UncertaintyFeedback
from edgecut.control.force import jacobian_force_estimate
from edgecut.control.learned import PolicyController
from edgecut.control.observation import OBSERVATION_NAMES
from edgecut.control.pi import PIGains
from edgecut.control.policy import LinearPolicy, load_policy, shipped_policy
from edgecut.control.recovery import PathRecovery
from edgecut.control.registry import (
    CONTROLLERS,
    ControllerSpec,
    check_scenario_controller,
    controller_spec,
    make_controller,
    paper_controller,
    scenario_radial,
)
from edgecut.control.schedules import (
    ConstantSchedule,
    Frame,
    GainSchedule,
    RadialSchedule,
    SideNormalSchedule,
    TwoPhaseSchedule,
)

__all__ = [
    "BeliefFilterLike",
    "BeliefModel",
    "CONTROLLERS",
    "ConstantSchedule",
    "ControllerSpec",
    "Frame",
    "GainSchedule",
    "LinearPolicy",
    "OBSERVATION_NAMES",
    "PIGains",
    "PathRecovery",
    "PolicyController",
    "RadialSchedule",
    "SideNormalSchedule",
    "TwoPhaseSchedule",
    "UncertaintyFeedback",
    "check_scenario_controller",
    "controller_spec",
    "jacobian_force_estimate",
    "load_policy",
    "make_controller",
    "paper_controller",
    "scenario_radial",
    "shipped_policy",
]
