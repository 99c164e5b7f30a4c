"""The named controllers: what ``--controller`` and ``[control] controller`` stand for.

A :class:`ControllerSpec` says which law, belief, direction and loop a name stands for;
:data:`CONTROLLERS` holds them by name, :func:`controller_spec` finds one.
:func:`edgecut.control.registry.make_controller` builds a spec into a controller. The
paper's controller is ``"paper"``.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

from edgecut.control.contact_estimator import EstimatorGains
from edgecut.control.memory import MemoryGains
from edgecut.control.pi import PIGains
from edgecut.control.probe import ProbeGains
from edgecut.exceptions import UnknownNameError

if TYPE_CHECKING:
    from edgecut.trial import Mode

__all__ = ["CONTROLLERS", "MEMORY", "PROBE", "ROBUST", "ControllerSpec", "controller_spec"]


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
        probe: The settings of deliberate touches of the flat
            (:class:`~edgecut.control.probe.FlatProbe` around the law); ``None`` for none.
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
    probe: ProbeGains | None = None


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

PROBE = dataclasses.replace(
    ROBUST,
    name="probe",
    description="robust with a deliberate sideways touch of the flat mid-path, the wall it "
    "finds a floor for the rest of the segment and for the fruit's later ones (docs/control.md)",
    probe=ProbeGains(),
)
"""``robust`` with a deliberate probe (:class:`~edgecut.control.probe.FlatProbe`)."""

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
        PROBE,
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


def controller_spec(name: str) -> ControllerSpec:
    """The :class:`ControllerSpec` called ``name``.

    Raises:
        UnknownNameError: With the list of the names there are.
    """
    try:
        return CONTROLLERS[name]
    except KeyError:
        raise UnknownNameError("controller", name, CONTROLLERS) from None
