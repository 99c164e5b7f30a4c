"""The external force on the tool estimated from the joint efforts through the Jacobian."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from scipy.linalg.lapack import dposv

from edgecut.robot.base import RobotState

__all__ = ["jacobian_force_estimate"]


def jacobian_force_estimate(arm: Any) -> Callable[[RobotState], np.ndarray]:
    """External force on the tool from the efforts: ``F = -(J Jᵀ)⁻¹ J τ`` (linear part, N).

    With the arm counterbalanced and moving slowly, the motors' efforts balance the force the
    world exerts on the tool, ``τ ≈ -Jᵀ F``; this inverts that map in the least-squares
    sense and returns ``F``, the force *on* the tool (a blade pressed against a wall reads
    the wall's push). ``arm`` is an :class:`edgecut.robot.ArmModel`. On an arm whose motors
    carry its weight (:attr:`~edgecut.robot.ArmModel.carries_weight`: a UR, a Franka; not
    the counterbalanced PR2) the model's gravity torques
    (:meth:`~edgecut.robot.ArmModel.gravity_torque`) are taken out of ``τ`` first.
    """
    weight = bool(getattr(arm, "carries_weight", False))

    def estimate(state: RobotState) -> np.ndarray:
        jac = arm.jacobian(state.q)
        tau = np.asarray(state.effort, dtype=np.float64)
        if weight:  # the efforts hold the arm's weight: the model's gravity torques out
            tau = tau - arm.gravity_torque(state.q)
        # The normal equations by LAPACK's Cholesky solver (a microsecond, against 18 for
        # an SVD); a singular posture (info != 0) falls back to the least-squares solution.
        _, wrench, info = dposv(jac @ jac.T, jac @ tau)
        if info != 0:
            wrench = np.linalg.lstsq(jac.T, tau, rcond=None)[0]
        return -np.asarray(wrench[:3])

    return estimate
