"""The registry of named controllers: what ``--controller`` and ``[control] controller`` name.

A :class:`ControllerSpec` says which law, belief, direction and loop a name stands for;
:func:`make_controller` builds it from a classifier's JSON (picklable, so every worker of a
campaign builds its own). The paper's controller is ``"paper"``.
"""

from __future__ import annotations

import dataclasses
import math
import threading
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Literal

import numpy as np

from edgecut.config import Scenario
from edgecut.control.contact_estimator import ContactEstimator, EstimatorGains
from edgecut.control.feedback import UncertaintyFeedback
from edgecut.control.force import jacobian_force_estimate
from edgecut.control.learned import PolicyController
from edgecut.control.memory import FruitMemory, MemoryGains
from edgecut.control.pi import PIGains
from edgecut.control.policy import shipped_policy
from edgecut.control.recovery import PathRecovery
from edgecut.control.schedules import (
    GainSchedule,
    RadialSchedule,
    SideNormalSchedule,
    TwoPhaseSchedule,
)
from edgecut.exceptions import ConfigError, InvalidValueError, UnknownNameError
from edgecut.medium import MediumClassifier
from edgecut.medium.filters import LogOddsFilter
from edgecut.robot.knife import PARING_KNIFE
from edgecut.robot.pr2 import pr2_right_arm

if TYPE_CHECKING:
    from edgecut.robot import ArmModel
    from edgecut.trial import Mode

__all__ = [
    "CONTROLLERS",
    "ControllerSpec",
    "check_scenario_controller",
    "controller_spec",
    "make_controller",
    "paper_controller",
    "scenario_radial",
]


@dataclass(frozen=True)
class ControllerSpec:
    """A named controller: the correction law, its belief, its direction and its loop.

    Attributes:
        name: The name (``--controller``).
        description: One line for ``--help`` and the report.
        mode: Trial mode, ``"paper"`` (24 segments) or ``"continuous"`` (every tick).
        law: ``"proportional"`` (the paper's), ``"integral"`` (boundary servo), ``"pi"``
            (the asymmetric PI law of :mod:`edgecut.control.pi`, with ``pi``) or
            ``"policy"`` (a learned policy, :class:`~edgecut.control.PolicyController`,
            with ``policy``).
        rate: Integral law's speed ``r`` (m/s) at ``p = 1``.
        filter_time_constant: Log-odds filter time constant (s); ``None`` for the raw belief.
        direction: ``"paper"`` (toward the centre, then up), ``"side_normal"`` or
            ``"radial"`` (from the knife's edge toward the fruit's centre,
            :class:`~edgecut.control.RadialSchedule`).
        recovery: Wrap it in :class:`~edgecut.control.PathRecovery` (back the path off when
            the belief stays 0.35 above the set point for 0.2 s; two tries, 1 mm each).
        setpoint: The belief that gives no correction: ``"half"`` (0.5, the paper's premise)
            or ``"pulp_belief"`` (the classifier's median belief on successful training
            trials, :attr:`~edgecut.medium.MediumClassifier.pulp_belief_`), or a number in
            (0, 1).
        contact_gain: Log-odds per newton of estimated external force along the correction's
            direction (the contact-aware belief of :class:`~edgecut.control.UncertaintyFeedback`);
            0 leaves it off.
        pi: The gains of ``law="pi"``.
        estimator: The settings of the RoboNinja-style peer
            (:class:`~edgecut.control.contact_estimator.ContactEstimator`), which replaces
            the law, the belief and the classifier; ``None`` for the others.
        memory: The settings of a memory across the segments of a fruit
            (:class:`~edgecut.control.memory.FruitMemory` around the law); ``None`` for
            none.
        policy: ``law="policy"``'s policy file: a file name in ``edgecut/control/policies/``
            (the shipped ones, :func:`shipped_policy`) or a path.
    """

    name: str
    description: str
    mode: Mode = "paper"
    law: Literal["proportional", "integral", "pi", "policy"] = "proportional"
    rate: float | None = None
    filter_time_constant: float | None = None
    direction: Literal["paper", "side_normal", "radial"] = "paper"
    setpoint: Literal["half", "pulp_belief"] | float = "half"
    recovery: bool = False
    contact_gain: float = 0.0
    pi: PIGains | None = None
    memory: MemoryGains | None = None
    estimator: EstimatorGains | None = None
    policy: str | None = None


ROBUST = ControllerSpec(
    "robust",
    "the asymmetric PI law on the contact-aware belief along the boundary normal, one "
    "correction per segment, with an entry bias and an end-of-path cap (docs/control.md)",
    # Found by CMA-ES on the posterior ensemble (scripts/tune_controller.py), the entry and
    # the end cap then set on the same tuning fruits (docs/control.md, "The robust
    # controller"); none of the fruits or worlds it is compared on afterwards.
    contact_gain=0.461,
    direction="radial",
    law="pi",
    setpoint=0.665,
    pi=PIGains(
        back_gain=0.00566,
        approach_gain=0.00417,
        back_rate=0.141,
        approach_rate=0.0419,
        end_cap=0.008,
        end_phase=0.9,
        entry_bias=0.002,
        entry_phase=0.1,
    ),
)
"""The robust controller: issue 17's; ``configs/paper.toml`` names it beside the paper's."""

assert ROBUST.pi is not None
_ROBUST_ABLATION = (
    dataclasses.replace(
        ROBUST,
        name="robust-no-contact",
        description="robust without the contact-aware term (the classifier's belief alone)",
        contact_gain=0.0,
    ),
    dataclasses.replace(
        ROBUST,
        name="robust-paper-axes",
        description="robust along the paper's two axes instead of the boundary normal",
        direction="paper",
    ),
    dataclasses.replace(
        ROBUST,
        name="robust-no-integral",
        description="robust without the integral term (an asymmetric proportional law)",
        pi=dataclasses.replace(ROBUST.pi, back_rate=0.0, approach_rate=0.0),
    ),
    dataclasses.replace(
        ROBUST,
        name="robust-no-entry",
        description="robust without the entry bias and the entry phase",
        pi=dataclasses.replace(ROBUST.pi, entry_bias=0.0, entry_phase=0.0),
    ),
    dataclasses.replace(
        ROBUST,
        name="robust-uncapped",
        description="robust without the end-of-path cap",
        pi=dataclasses.replace(ROBUST.pi, end_cap=0.01),
    ),
)

MEMORY = dataclasses.replace(
    ROBUST,
    name="memory",
    description="robust steered by a fruit-level belief about the boundary, learnt from the "
    "fruit's earlier segments' corrections and outcomes (docs/control.md)",
    memory=MemoryGains(),
)
"""The controller with memory: ``robust`` within a segment, a fruit's belief between them."""

CONTROLLERS: dict[str, ControllerSpec] = {
    c.name: c
    for c in (
        ControllerSpec("paper", "the paper's: one correction per segment, proportional"),
        ControllerSpec(
            "paper-continuous", "the paper's law at every 10 ms tick", mode="continuous"
        ),
        ControllerSpec(
            "paper-filtered",
            "the paper's law at every tick on a log-odds filtered belief (0.2 s)",
            mode="continuous",
            filter_time_constant=0.2,
        ),
        ControllerSpec(
            "servo-half",
            "the servo steering to Pr(peel) = 0.5 (the paper's premise) instead",
            mode="continuous",
            law="integral",
            rate=0.005,
            filter_time_constant=0.2,
            setpoint="half",
        ),
        ControllerSpec(
            "servo-raw",
            "integral boundary servo (5 mm/s) at every tick, raw belief",
            mode="continuous",
            law="integral",
            rate=0.005,
            setpoint="pulp_belief",
        ),
        ControllerSpec(
            "servo",
            "integral boundary servo (5 mm/s) at every tick, filtered belief (0.2 s)",
            mode="continuous",
            law="integral",
            rate=0.005,
            filter_time_constant=0.2,
            setpoint="pulp_belief",
        ),
        ControllerSpec(
            "servo-recover",
            "the servo, backing the path off and re-entering 1 mm further in when caught",
            mode="continuous",
            law="integral",
            rate=0.005,
            filter_time_constant=0.2,
            recovery=True,
            setpoint="pulp_belief",
        ),
        ControllerSpec(
            "servo-side-normal",
            "the servo along the knife's side normal instead of the paper's two axes",
            mode="continuous",
            law="integral",
            rate=0.005,
            filter_time_constant=0.2,
            direction="side_normal",
            setpoint="pulp_belief",
        ),
        ControllerSpec(
            "paper-contact",
            "the paper's law, one correction per segment, on the contact-aware belief "
            "(0.5 log-odds per newton of estimated force along the correction)",
            contact_gain=0.5,
        ),
        ControllerSpec(
            "paper-contact-recover",
            "paper-contact, backing the path off and re-entering 1 mm further in when caught",
            contact_gain=0.5,
            recovery=True,
        ),
        ControllerSpec(
            "paper-radial",
            "the paper's law along the boundary normal (from the knife's edge toward the "
            "fruit's centre) instead of its two axes, raw belief",
            direction="radial",
        ),
        ControllerSpec(
            "paper-contact-radial",
            "paper-contact along the boundary normal: from the knife's edge toward the "
            "fruit's centre, instead of the paper's two axes",
            contact_gain=0.5,
            direction="radial",
        ),
        ControllerSpec(
            "paper-contact-radial-recover",
            "paper-contact-radial, backing the path off and re-entering 1 mm further in "
            "when caught",
            contact_gain=0.5,
            direction="radial",
            recovery=True,
        ),
        ROBUST,
        MEMORY,
        ControllerSpec(
            "roboninja",
            "a RoboNinja-style peer: the boundary estimated from contact events (force along "
            "the boundary normal), followed at a tolerance that grows at each contact, the "
            "estimate kept across a fruit's segments (docs/control.md)",
            mode="continuous",
            direction="radial",
            estimator=EstimatorGains(),
        ),
        ControllerSpec(
            "paper-continuous-contact",
            "the paper's law at every tick on the contact-aware belief",
            mode="continuous",
            contact_gain=0.5,
        ),
        ControllerSpec(
            "servo-contact",
            "the servo on the contact-aware belief",
            mode="continuous",
            law="integral",
            rate=0.005,
            filter_time_constant=0.2,
            setpoint="pulp_belief",
            contact_gain=0.5,
        ),
        *_ROBUST_ABLATION,
        ControllerSpec(
            "ars",
            "a linear policy on edgecut/Scoop-v0's observation along the boundary normal, "
            "one correction per segment, learned by augmented random search on the "
            "posterior ensemble (edgecut learn; docs/control.md)",
            direction="radial",
            law="policy",
            policy="ars.json",
        ),
    )
}
"""The controllers :func:`make_controller` builds, by name."""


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


def controller_spec(name: str) -> ControllerSpec:
    """The :class:`ControllerSpec` called ``name``.

    Raises:
        UnknownNameError: With the list of the names there are.
    """
    try:
        return CONTROLLERS[name]
    except KeyError:
        raise UnknownNameError("controller", name, CONTROLLERS) from None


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
) -> UncertaintyFeedback | PathRecovery | FruitMemory | ContactEstimator | PolicyController:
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
