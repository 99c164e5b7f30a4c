"""The registry of named controllers: each name built into a controller.

The names and what each stands for (:class:`ControllerSpec`, :data:`CONTROLLERS`) are
:mod:`edgecut.control.specs`'; :func:`make_controller` builds one from a classifier's JSON
(picklable, so every worker of a campaign builds its own). The paper's controller is
``"paper"``.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from edgecut.config import Scenario
from edgecut.control.contact_estimator import ContactEstimator
from edgecut.control.feedback import UncertaintyFeedback
from edgecut.control.force import jacobian_force_estimate
from edgecut.control.learned import PolicyController
from edgecut.control.memory import FruitMemory
from edgecut.control.policy import shipped_policy
from edgecut.control.probe import FlatProbe
from edgecut.control.recovery import PathRecovery
from edgecut.control.schedules import (
    GainSchedule,
    RadialSchedule,
    SideNormalSchedule,
    TwoPhaseSchedule,
)
from edgecut.control.specs import (
    CONTROLLERS,
    MEMORY,
    ROBUST,
    ControllerSpec,
    controller_spec,
)
from edgecut.exceptions import ConfigError, InvalidValueError
from edgecut.medium import MediumClassifier
from edgecut.medium.filters import LogOddsFilter
from edgecut.robot.knife import PARING_KNIFE
from edgecut.robot.pr2 import pr2_right_arm

if TYPE_CHECKING:
    from edgecut.robot import ArmModel

__all__ = [
    "CONTROLLERS",
    "MEMORY",
    "ROBUST",
    "ControllerSpec",
    "check_scenario_controller",
    "controller_spec",
    "make_controller",
    "paper_controller",
    "scenario_radial",
]


_ARMS = threading.local()


def _pr2_arm() -> ArmModel:
    """The PR2 right arm's model (the default robot's arm), built once per thread.

    Per thread, not per process: an :class:`~edgecut.robot.ArmModel` computes its Jacobian in
    its own ``MjData``, which two threads' controllers must not share (Dask workers run
    trials in threads).
    """
    arm = getattr(_ARMS, "pr2", None)
    if arm is None:
        arm = _ARMS.pr2 = pr2_right_arm()
    return arm


def make_controller(
    name: str | ControllerSpec,
    classifier: dict[str, Any],
    toward_center: Sequence[float],
    gain: float = 0.01,
    switch: float = 0.5,
    control_dt: float = 0.01,
    arm: ArmModel | None = None,
    center: Sequence[float] | None = None,
    tool_point: Sequence[float] | None = None,
) -> (
    UncertaintyFeedback
    | PathRecovery
    | FruitMemory
    | FlatProbe
    | ContactEstimator
    | PolicyController
):
    """Build the controller called ``name`` (see :data:`CONTROLLERS`).

    A module-level factory (picklable through :func:`functools.partial`) so every worker
    of a campaign builds its own controller from the classifier's JSON.

    Args:
        name: A key of :data:`CONTROLLERS`, or a :class:`ControllerSpec` outside the
            registry, e.g. a variant with other gains
            (``dataclasses.replace(controller_spec("robust"), contact_gain=1.0)``), as a
            policy search builds them.
        classifier: :meth:`MediumClassifier.to_dict` of the trained classifier.
        toward_center: Horizontal direction (3,) from the segment's rim to the fruit's axis.
        gain: Gain ``g`` (m).
        switch: Path phase of the switch from the first to the second direction.
        control_dt: Control period (s), the filter's step in continuous mode.
        arm: The arm the controller runs on: its joint count is the classifier's input,
            its Jacobian turns efforts into a force estimate (controllers with a
            contact-aware belief); ``None`` for the PR2 right arm.
        center: (3,) centre of the fruit's cut face (root frame, m), for the controllers
            that correct along the boundary normal (``direction="radial"``).
        tool_point: (3,) the blade's point (tool frame, m) those controllers move away from
            the peel; ``None`` for the middle of the paring knife's edge.

    Raises:
        UnknownNameError: If ``name`` is not a controller; the message lists those there are.
        InvalidValueError: If a radial controller is asked for without ``center``, or a
            policy's direction is not its spec's.
        ModelFileError: If a learned controller's policy file is bad.
    """
    spec = name if isinstance(name, ControllerSpec) else controller_spec(name)
    name = spec.name
    if spec.estimator is not None:
        if center is None:
            raise InvalidValueError(
                f"controller {name!r} follows the boundary normal: pass center=(x, y, z) "
                "(the scenario's fruit.center); got None"
            )
        return ContactEstimator(
            RadialSchedule(
                center,
                gain=gain,
                tool_point=PARING_KNIFE.edge_mid_in_tool if tool_point is None else tool_point,
            ),
            jacobian_force_estimate(arm if arm is not None else _pr2_arm()),
            spec.estimator,
            name=spec.name,
        )
    model = MediumClassifier.from_dict(classifier)
    schedule: GainSchedule
    if spec.direction == "side_normal":
        schedule = SideNormalSchedule(gain=gain)
    elif spec.direction == "radial":
        if center is None:
            raise InvalidValueError(
                f"controller {name!r} corrects toward the fruit's centre: pass center=(x, y, z) "
                "(the scenario's fruit.center); got None"
            )
        schedule = RadialSchedule(
            center,
            gain=gain,
            tool_point=PARING_KNIFE.edge_mid_in_tool if tool_point is None else tool_point,
        )
    else:
        schedule = TwoPhaseSchedule.paper(toward_center, gain=gain, switch=switch)
    if spec.law == "policy":
        return _policy_controller(spec, model, schedule, arm)
    belief_filter = None
    if spec.filter_time_constant is not None:
        step = control_dt if spec.mode == "continuous" else 1.0
        belief_filter = LogOddsFilter(spec.filter_time_constant / step)
    setpoint = 0.5
    if not isinstance(spec.setpoint, str):
        setpoint = float(spec.setpoint)
    elif spec.setpoint == "pulp_belief":
        if model.pulp_belief_ is None:
            raise InvalidValueError(
                f"controller {name!r} steers to the classifier's pulp_belief, which this "
                "model file does not hold (written by an older edgecut); retrain it"
            )
        setpoint = float(model.pulp_belief_)
    ctl = UncertaintyFeedback(
        model,
        schedule,
        belief_filter=belief_filter,
        name=spec.name,
        law=spec.law,
        rate=spec.rate,
        setpoint=setpoint,
        contact_gain=spec.contact_gain,
        pi=spec.pi,
        n_joints=7 if arm is None else arm.n_joints,
        force_estimate=(
            jacobian_force_estimate(arm if arm is not None else _pr2_arm())
            if spec.contact_gain > 0.0
            else None
        ),
    )
    if spec.recovery:
        return PathRecovery(ctl, trigger=min(setpoint + 0.35, 0.95), trigger_time=0.2, bias=0.001)
    if spec.memory is not None:
        return FruitMemory(ctl, spec.memory, name=spec.name)
    if spec.probe is not None:
        force = jacobian_force_estimate(arm if arm is not None else _pr2_arm())
        return FlatProbe(ctl, force, spec.probe, name=spec.name)
    return ctl


def _policy_controller(
    spec: ControllerSpec, model: MediumClassifier, schedule: GainSchedule, arm: ArmModel | None
) -> PolicyController:
    """``law="policy"``: the spec's policy file on the schedule its direction names."""
    if spec.policy is None or spec.mode != "paper":
        raise InvalidValueError(
            f"controller {spec.name!r} has law='policy': it needs policy=FILE and "
            f"mode='paper'; got policy={spec.policy!r}, mode={spec.mode!r}"
        )
    policy = shipped_policy(spec.policy)
    if policy.direction != spec.direction:
        raise InvalidValueError(
            f"controller {spec.name!r} corrects along {spec.direction!r}, but its policy "
            f"{spec.policy!r} was trained along {policy.direction!r}"
        )
    robot_arm = arm if arm is not None else _pr2_arm()
    return PolicyController(
        policy,
        model,
        schedule,
        jacobian_force_estimate(robot_arm),
        robot_arm.effort_limit,
        name=spec.name,
    )


def paper_controller(
    classifier: dict[str, Any],
    toward_center: Sequence[float],
    gain: float = 0.01,
    switch: float = 0.5,
) -> UncertaintyFeedback:
    """The paper's controller: toward the fruit's centre, then upward, gain 0.01 m.

    ``make_controller("paper", ...)``; see :func:`make_controller` for the arguments.
    """
    ctl = make_controller("paper", classifier, toward_center, gain=gain, switch=switch)
    assert isinstance(ctl, UncertaintyFeedback)
    return ctl


def scenario_radial(scenario: Scenario) -> np.ndarray:
    """Unit horizontal vector from the fruit's axis toward the scooped segment's rim."""
    az = scenario.fruit.azimuth
    return np.array([math.cos(az), math.sin(az), 0.0])


def check_scenario_controller(scenario: Scenario, source: str = "scenario") -> None:
    """Refuse a scenario whose ``[control] controller`` names no controller of the registry.

    The scenario schema (:mod:`edgecut.config`) sits below the registry and cannot know its
    names; whoever loads a scenario to run it calls this before any work starts.

    Raises:
        ConfigError: Naming the field, the names there are and what came.
    """
    name = scenario.control.controller
    if name != "none" and name not in CONTROLLERS:
        names = ", ".join(sorted(CONTROLLERS))
        raise ConfigError(
            f"invalid scenario {source}: field 'control.controller' must be one of {names} "
            f"or 'none'; got {name!r}"
        )
