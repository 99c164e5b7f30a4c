"""Robots: the ``Robot`` protocol, arm kinematics over MuJoCo models, and the PR2 arm.

- :class:`Pose`, :class:`RobotState`, :class:`Robot`: what a robot (real or simulated)
  reports and offers a controller.
- :class:`ArmModel`: FK, Jacobian and damped-least-squares IK of any arm in a MuJoCo model
  (its FK/Jacobian core in :mod:`edgecut.robot.kinematics`).
- :func:`load_urdf_spec`, :func:`read_urdf_limits`: URDF loading (:mod:`edgecut.robot.urdf`).
- :func:`pr2_spec`, :func:`pr2_right_arm`: the PR2 right arm from its packaged URDF.
"""

from __future__ import annotations

from edgecut.robot.arm import DEFAULT_DAMPING, DEFAULT_POSTURE_GAIN, ArmModel, IKResult
from edgecut.robot.base import Pose, Robot, RobotState, StateBlock
from edgecut.robot.pr2 import (
    PR2_DEFAULT_POSTURE,
    PR2_EFFORT_LIMITS,
    PR2_JOINT_NAMES,
    PR2_PID_GAINS,
    PR2_ROOT_BODY,
    PR2_SOFT_LIMITS,
    PR2_TIMESTEP,
    PR2_TOOL_OFFSET,
    PR2_TOOL_PARENT,
    PR2_TOOL_SITE,
    PR2_URDF_LIMITS,
    PR2_VELOCITY_LIMITS,
    pr2_right_arm,
    pr2_spec,
    pr2_urdf_text,
)
from edgecut.robot.urdf import (
    UrdfJointLimits,
    load_urdf_spec,
    read_urdf_limits,
    velocity_limit_numeric_name,
)

__all__ = [
    "DEFAULT_DAMPING",
    "DEFAULT_POSTURE_GAIN",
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
    "ArmModel",
    "IKResult",
    "Pose",
    "Robot",
    "RobotState",
    "StateBlock",
    "UrdfJointLimits",
    "load_urdf_spec",
    "pr2_right_arm",
    "pr2_spec",
    "pr2_urdf_text",
    "read_urdf_limits",
    "velocity_limit_numeric_name",
]
