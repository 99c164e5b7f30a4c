"""The physics world as a MuJoCo spec: the PR2 right arm, a knife at its tool frame, motors.

:func:`build_world_spec` builds it; the names of its tool site, root body, knife body and
edge site are the constants below. The fruit has no geometry here: it acts only through
the tissue law's force (:mod:`edgecut.sim.tissue`).
"""

from __future__ import annotations

import copy
import functools

import mujoco

from edgecut.robot.knife import PARING_KNIFE, Knife
from edgecut.robot.pr2 import PR2_JOINT_NAMES as PR2_ARM_JOINTS
from edgecut.robot.pr2 import pr2_spec

__all__ = ["EDGE_SITE", "KNIFE_BODY", "ROOT_BODY", "TOOL_SITE", "build_world_spec", "world_model"]

TOOL_SITE = "r_gripper_tool_frame"
ROOT_BODY = "torso_lift_link"
KNIFE_BODY = "knife"
EDGE_SITE = "knife_edge"


def build_world_spec(knife: Knife = PARING_KNIFE) -> mujoco.MjSpec:
    """The physics world: the PR2 arm with a knife at its tool frame and a motor per joint.

    The fruit has no MuJoCo geometry in the physics model: it acts only through the tissue
    law's force, so one compiled model serves every fruit.
    """
    spec = pr2_spec()
    wrist = spec.body("r_wrist_roll_link")
    body = wrist.add_body(name=KNIFE_BODY, pos=[0.18, 0.0, 0.0])
    blade_center = [
        knife.blade_start + 0.5 * knife.blade_length,
        0.0,
        -knife.edge_offset + 0.5 * knife.blade_width,
    ]
    body.add_geom(
        name="blade",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[0.5 * knife.blade_length, 0.5 * knife.blade_thickness, 0.5 * knife.blade_width],
        pos=blade_center,
        contype=0,
        conaffinity=0,
        mass=0.6 * knife.mass,
        rgba=[0.8, 0.82, 0.85, 1.0],
    )
    body.add_geom(
        name="handle",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[0.045, 0.007, 0.011],
        pos=[knife.blade_start - 0.045, 0.0, 0.0],
        contype=0,
        conaffinity=0,
        mass=0.4 * knife.mass,
        rgba=[0.25, 0.15, 0.08, 1.0],
    )
    body.add_site(name=EDGE_SITE, pos=list(knife.edge_mid_in_tool), size=[0.002, 0.0, 0.0])
    for name in PR2_ARM_JOINTS:
        act = spec.add_actuator(name=f"{name}_motor", target=name)
        act.trntype = mujoco.mjtTrn.mjTRN_JOINT
    return spec


def world_model(knife: Knife, timestep: float) -> mujoco.MjModel:
    """The physics model for a knife and a timestep: a copy of one compiled per process.

    Nothing of the fruit or the tissue is in the model, so a campaign over many tissue
    parameter sets compiles it once; each world gets its own copy (``mj_copyModel``, a
    fraction of a compile), so a world that changes its model's options changes no
    other's. Divergence raises instead of MuJoCo's silent reset (``mjDSBL_AUTORESET``).
    """
    return copy.copy(_compiled_model(knife, timestep))


@functools.lru_cache(maxsize=8)
def _compiled_model(knife: Knife, timestep: float) -> mujoco.MjModel:
    spec = build_world_spec(knife)
    spec.option.timestep = timestep
    model = spec.compile()
    model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_AUTORESET)
    return model
