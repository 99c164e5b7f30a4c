"""URDF loading for MuJoCo: a URDF as an :class:`mujoco.MjSpec`, and its joint limits.

:func:`load_urdf_spec` keeps every link as a named body and stores each joint's URDF
velocity limit as a numeric named :func:`velocity_limit_numeric_name`;
:func:`read_urdf_limits` reads the ``<limit>`` and ``safety_controller`` of every joint.
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy.typing as npt

from edgecut._validation import as_finite_array, describe
from edgecut.exceptions import InvalidValueError, UnknownNameError
from edgecut.robot.base import Pose

__all__ = [
    "UrdfJointLimits",
    "compile_arm_file",
    "load_urdf_spec",
    "read_urdf_limits",
    "velocity_limit_numeric_name",
]

#: Suffix of the numeric that holds a joint's velocity limit.
_VELOCITY_SUFFIX = "/velocity_limit"


def velocity_limit_numeric_name(joint: str) -> str:
    """Name of the model numeric that holds ``joint``'s velocity limit [rad/s or m/s].

    A prefix added when a spec is attached into another applies to both the joint and the
    numeric, so the pair still matches; a suffix does not.
    """
    return joint + _VELOCITY_SUFFIX


@dataclass(frozen=True)
class UrdfJointLimits:
    """The ``<limit>`` of one URDF joint (``None`` where the URDF gives none).

    Attributes:
        type: URDF joint type (``revolute``, ``continuous``, ``prismatic``, ...).
        lower: Lower position limit [rad or m].
        upper: Upper position limit [rad or m].
        effort: Effort limit [N·m or N].
        velocity: Velocity limit [rad/s or m/s].
        soft_lower: ``safety_controller`` soft lower limit [rad or m].
        soft_upper: ``safety_controller`` soft upper limit [rad or m].
    """

    type: str
    lower: float | None
    upper: float | None
    effort: float | None
    velocity: float | None
    soft_lower: float | None
    soft_upper: float | None


def _float_attr(element: ET.Element | None, name: str) -> float | None:
    if element is None or element.get(name) is None:
        return None
    return float(element.get(name, "nan"))


def read_urdf_limits(text: str) -> dict[str, UrdfJointLimits]:
    """Read every non-fixed joint's limits from URDF text, in document order.

    Args:
        text: The URDF document.

    Returns:
        Joint name -> :class:`UrdfJointLimits`.

    Raises:
        InvalidValueError: If ``text`` is not XML with a ``<robot>`` root.
    """
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise InvalidValueError(f"text must be a URDF document; XML parse failed: {exc}") from None
    if root.tag != "robot":
        raise InvalidValueError(f"text must be a URDF document (<robot> root); got <{root.tag}>")
    limits: dict[str, UrdfJointLimits] = {}
    for joint in root.iter("joint"):
        jtype = joint.get("type", "")
        if jtype == "fixed":
            continue
        limit = joint.find("limit")
        safety = joint.find("safety_controller")
        limits[joint.get("name", "")] = UrdfJointLimits(
            type=jtype,
            lower=_float_attr(limit, "lower") if jtype != "continuous" else None,
            upper=_float_attr(limit, "upper") if jtype != "continuous" else None,
            effort=_float_attr(limit, "effort"),
            velocity=_float_attr(limit, "velocity"),
            soft_lower=_float_attr(safety, "soft_lower_limit"),
            soft_upper=_float_attr(safety, "soft_upper_limit"),
        )
    return limits


def load_urdf_spec(
    path: str | os.PathLike[str] | None = None, *, text: str | None = None
) -> mujoco.MjSpec:
    """Load a URDF as an :class:`mujoco.MjSpec` that keeps every link as a named body.

    MuJoCo's URDF import fuses fixed links (and the root link) into their parents by
    default; here ``fusestatic`` is turned off, so the root link becomes a body under the
    world and fixed links such as a tool frame stay bodies, each named after its link.
    Each joint's URDF ``velocity`` limit is stored as a numeric named
    :func:`velocity_limit_numeric_name` (MuJoCo itself reads ``effort`` into
    ``actfrcrange`` and ``damping`` into the joint).

    Args:
        path: URDF file (meshes are looked up relative to it).
        text: URDF document, instead of ``path``.

    Returns:
        A new, uncompiled spec.

    Raises:
        InvalidValueError: If neither or both of ``path`` and ``text`` are given, the file
            cannot be read or MuJoCo refuses it.
    """
    if (path is None) == (text is None):
        raise InvalidValueError(
            f"give exactly one of path and text; got path={path!r} and text={describe(text)}"
        )
    try:
        if path is not None:
            text = Path(path).read_text()
            spec = mujoco.MjSpec.from_file(str(path))
        else:
            assert text is not None
            spec = mujoco.MjSpec.from_string(text)
    except (OSError, ValueError) as exc:
        where = f"path {str(path)!r}" if path is not None else "text"
        raise InvalidValueError(
            f"{where} must be a URDF MuJoCo can load; got error: {exc}"
        ) from None
    spec.compiler.fusestatic = False
    for name, lim in read_urdf_limits(text).items():
        if lim.velocity is not None and lim.velocity > 0.0:
            spec.add_numeric(name=velocity_limit_numeric_name(name), data=[lim.velocity])
    return spec


def compile_arm_file(
    path: str | os.PathLike[str],
    tool_site: str,
    tool_link: str | None = None,
    tool_offset: npt.ArrayLike = (0.0, 0.0, 0.0),
    tool_quaternion: npt.ArrayLike = (1.0, 0.0, 0.0, 0.0),
) -> mujoco.MjModel:
    """The compiled model of an MJCF or URDF file, with a tool site added to ``tool_link``.

    What :meth:`edgecut.robot.ArmModel.from_file` loads (its arguments, its errors).
    """
    file = Path(path)
    if not file.is_file():
        raise InvalidValueError(f"path must be an existing MJCF or URDF file; got {str(path)!r}")
    try:
        tag = ET.parse(file).getroot().tag
    except ET.ParseError as exc:
        raise InvalidValueError(f"path {str(path)!r} must be an XML file; got: {exc}") from None
    if tag == "robot":
        spec = load_urdf_spec(file)
    elif tag == "mujoco":
        try:
            spec = mujoco.MjSpec.from_file(str(file))
        except ValueError as exc:
            raise InvalidValueError(f"path {str(path)!r}: MuJoCo refused it: {exc}") from None
    else:
        raise InvalidValueError(
            f"path {str(path)!r} must be MJCF (<mujoco>) or URDF (<robot>); got <{tag}>"
        )
    if tool_link is not None:
        offset = as_finite_array(tool_offset, "tool_offset", shape=(3,))
        try:
            quat = Pose(offset, as_finite_array(tool_quaternion, "tool_quaternion")).quaternion
        except InvalidValueError as exc:
            raise InvalidValueError(f"tool_quaternion: {exc}") from None
        body = spec.body(str(tool_link))
        if body is None:
            raise UnknownNameError("body", tool_link, [b.name for b in spec.bodies])
        body.add_site(name=str(tool_site), pos=offset.tolist(), quat=quat.tolist())
    try:
        model = spec.compile()
    except ValueError as exc:
        raise InvalidValueError(f"path {str(path)!r}: MuJoCo could not compile it: {exc}") from None
    return model
