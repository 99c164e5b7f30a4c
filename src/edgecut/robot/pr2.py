"""The PR2 right arm: MuJoCo spec, arm model and the stock controller's gains.

Everything comes from the packaged ``assets/pr2_right_arm.urdf`` (``pr2_description``
1.13.1, BSD licence, Willow Garage; see ``assets/LICENSE-pr2_description.txt``) except the
PID gains, which are the PR2 controller configuration's (see ``PR2_PID_GAINS``).

Frames are named after the PR2's: every URDF link is a body of the same name, rooted at
``torso_lift_link`` (welded to the world at the origin), and the tool frame is the site
``r_gripper_tool_frame``.
"""

from __future__ import annotations

from importlib.resources import files
from types import MappingProxyType
from typing import Final

import mujoco
import numpy as np

from edgecut.robot.arm import ArmModel
from edgecut.robot.urdf import UrdfJointLimits, load_urdf_spec, read_urdf_limits

__all__ = [
    "PR2_DEFAULT_POSTURE",
    "PR2_EFFORT_LIMITS",
    "PR2_JOINT_NAMES",
    "PR2_PID_GAINS",
    "PR2_ROOT_BODY",
    "PR2_SOFT_LIMITS",
    "PR2_TIMESTEP",
    "PR2_TOOL_OFFSET",
    "PR2_TOOL_PARENT",
    "PR2_TOOL_SITE",
    "PR2_URDF_LIMITS",
    "PR2_VELOCITY_LIMITS",
    "pr2_right_arm",
    "pr2_spec",
    "pr2_urdf_text",
]

#: Body every pose is expressed in.
PR2_ROOT_BODY: Final = "torso_lift_link"
#: Site of the tool frame.
PR2_TOOL_SITE: Final = "r_gripper_tool_frame"
#: Body that carries the tool site, and the site's offset along its x axis [m]
#: (``r_gripper_palm_joint`` + ``r_gripper_tool_joint`` of the URDF).
PR2_TOOL_PARENT: Final = "r_wrist_roll_link"
PR2_TOOL_OFFSET: Final = 0.18
#: The first moving body of the arm; it and its descendants get ``gravcomp``.
_FIRST_ARM_BODY: Final = "r_shoulder_pan_link"
#: Physics timestep [s]: the PR2's controllers run at 1 kHz.
PR2_TIMESTEP: Final = 0.001

#: The arm's joints, shoulder to wrist.
PR2_JOINT_NAMES: Final = (
    "r_shoulder_pan_joint",
    "r_shoulder_lift_joint",
    "r_upper_arm_roll_joint",
    "r_elbow_flex_joint",
    "r_forearm_roll_joint",
    "r_wrist_flex_joint",
    "r_wrist_roll_joint",
)

#: Default posture [rad], in :data:`PR2_JOINT_NAMES` order: the elbow out to the side
#: and below the shoulder, every joint well inside its soft limits, with the tool frame at
#: about (0.75, -0.20, -0.20) m in ``torso_lift_link`` (in front of the robot, below the
#: shoulder, where a fruit on a table sits) and its x axis pointing forward and 45° down.
#: Found by minimising the pose error to that target plus a small pull toward the middle
#: of the soft limits (scipy, 40 random starts), rounded to 0.01 rad.
PR2_DEFAULT_POSTURE: Final = (-0.56, 0.17, -1.56, -1.44, -2.41, -1.10, -2.09)

#: Stock PR2 arm controller gains (joint PID at 1 kHz): joint -> (p [N·m/rad],
#: i [N·m/(rad·s)], d [N·m·s/rad], i_clamp [N·m]). From the PR2 controller configuration
#: (see the reference notes); wrist flex and roll are "about" these values there.
PR2_PID_GAINS: Final = MappingProxyType(
    {
        "r_shoulder_pan_joint": (2400.0, 800.0, 18.0, 4.0),
        "r_shoulder_lift_joint": (1200.0, 700.0, 10.0, 4.0),
        "r_upper_arm_roll_joint": (1000.0, 600.0, 6.0, 4.0),
        "r_elbow_flex_joint": (700.0, 450.0, 4.0, 4.0),
        "r_forearm_roll_joint": (300.0, 300.0, 6.0, 2.0),
        "r_wrist_flex_joint": (300.0, 300.0, 4.0, 2.0),
        "r_wrist_roll_joint": (300.0, 300.0, 4.0, 2.0),
    }
)

_URDF_RESOURCE = files("edgecut.robot").joinpath("assets", "pr2_right_arm.urdf")


def pr2_urdf_text() -> str:
    """The packaged PR2 right-arm URDF document."""
    return _URDF_RESOURCE.read_text(encoding="utf-8")


def _limits_table() -> dict[str, UrdfJointLimits]:
    limits = read_urdf_limits(pr2_urdf_text())
    return {name: limits[name] for name in PR2_JOINT_NAMES}


#: Every arm joint's URDF limits, read from the packaged URDF at import.
PR2_URDF_LIMITS: Final = MappingProxyType(_limits_table())
#: Joint velocity limits [rad/s] from the URDF.
PR2_VELOCITY_LIMITS: Final = MappingProxyType(
    {n: float(lim.velocity or np.inf) for n, lim in PR2_URDF_LIMITS.items()}
)
#: Joint effort limits [N·m] from the URDF: 30 on the five proximal joints, 10 on wrist
#: flex and roll.
PR2_EFFORT_LIMITS: Final = MappingProxyType(
    {n: float(lim.effort or np.inf) for n, lim in PR2_URDF_LIMITS.items()}
)
#: ``safety_controller`` soft position limits [rad] (±inf for the continuous joints); the
#: real PR2 pushes back beyond them. The MuJoCo model uses the hard URDF limits.
PR2_SOFT_LIMITS: Final = MappingProxyType(
    {
        n: (
            -np.inf if lim.soft_lower is None else lim.soft_lower,
            np.inf if lim.soft_upper is None else lim.soft_upper,
        )
        for n, lim in PR2_URDF_LIMITS.items()
    }
)


def pr2_spec() -> mujoco.MjSpec:
    """The PR2 right arm as a new :class:`mujoco.MjSpec` for a simulator to extend.

    What it holds:

    - every URDF link as a body of the same name under ``torso_lift_link``, a static
      body at the world origin (``fusestatic`` is off, so fixed links such as
      ``r_gripper_palm_link`` and ``r_gripper_tool_frame`` stay bodies a knife can be
      attached to);
    - the site ``r_gripper_tool_frame`` 0.18 m along x of ``r_wrist_roll_link``;
    - the seven hinge joints of :data:`PR2_JOINT_NAMES` with the URDF's limits (forearm
      roll and wrist roll continuous, i.e. unlimited), damping, and effort limits in
      ``actfrcrange`` with ``actfrclimited`` on (30 N·m proximal, 10 N·m wrist);
    - velocity limits as numerics ``"<joint>/velocity_limit"`` (see
      :func:`~edgecut.robot.urdf.velocity_limit_numeric_name`) and in
      :data:`PR2_VELOCITY_LIMITS`;
    - ``gravcomp = 1`` on ``r_shoulder_pan_link`` and every body below it, modelling the
      PR2's spring counterbalance as perfect (a passive force, so it never shows in the
      actuator efforts);
    - ``option.timestep`` = 0.001 s.

    No actuators: the simulator adds its own. No rotor armature either: the reductions
    are known (pan 63.2, lift 61.9, upper arm roll 32.7, elbow 36.2, forearm roll 90.5,
    wrist 60.2 per motor) but the motors' rotor inertia is not in our sources, so any
    armature (rotor inertia × reduction²) would be a guess; a simulator that wants one
    can set ``spec.joint(name).armature``.

    Returns:
        A new, uncompiled spec (each call builds a fresh one).
    """
    spec = load_urdf_spec(text=pr2_urdf_text())
    spec.modelname = "pr2_right_arm"
    spec.option.timestep = PR2_TIMESTEP
    first = spec.body(_FIRST_ARM_BODY)
    for body in [first, *first.find_all(mujoco.mjtObj.mjOBJ_BODY)]:
        body.gravcomp = 1.0
    for name in PR2_JOINT_NAMES:
        joint = spec.joint(name)
        joint.actfrclimited = mujoco.mjtLimited.mjLIMITED_TRUE
    spec.body(PR2_TOOL_PARENT).add_site(name=PR2_TOOL_SITE, pos=[PR2_TOOL_OFFSET, 0.0, 0.0])
    return spec


def pr2_right_arm() -> ArmModel:
    """The PR2 right arm's :class:`ArmModel`: the compiled :func:`pr2_spec`.

    Tool site ``r_gripper_tool_frame``, root ``torso_lift_link``, joints
    :data:`PR2_JOINT_NAMES`, posture :data:`PR2_DEFAULT_POSTURE`, velocity limits from
    the URDF.
    """
    model = pr2_spec().compile()
    return ArmModel(
        model,
        PR2_TOOL_SITE,
        PR2_ROOT_BODY,
        PR2_JOINT_NAMES,
        posture=PR2_DEFAULT_POSTURE,
    )
