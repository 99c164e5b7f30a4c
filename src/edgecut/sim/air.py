r"""Any arm alone in the air: a URDF's arm under joint position control and gravity.

:class:`AirArm` implements :class:`~edgecut.robot.Robot` for an arm model that is not the
embedded simulator's PR2 (a UR, a Franka, a Kinova: any :class:`~edgecut.robot.ArmModel`,
typically a robot file's ``[arm] model = "urdf"``). There is no knife contact and no fruit:
it is the dry run of docs/real-arm.md ("the arm in the air") in simulation, what
``edgecut serve-sim`` plays for such a robot file, so that the whole real-arm path of an arm
with any number of joints can be tried and tested without hardware.

Each joint follows its target through a PD law with gravity and Coriolis feed-forward, as
a position-controlled industrial arm's joint servo does:

.. math::

    \tau = b(q, \dot q) + M_{ii}(q_0)\,\bigl(\omega^2 (q^* - q) - 2 \zeta \omega \dot q\bigr)

with :math:`b` MuJoCo's ``qfrc_bias`` (gravity, Coriolis, centrifugal) at the current state,
:math:`M_{ii}(q_0)` the joint-space inertia's diagonal at the start posture (fixed gains),
:math:`\omega = 2 \pi f` the servo bandwidth and :math:`\zeta` its damping ratio. The
reported effort is :math:`\tau` (a commanded effort, as a UR or the PR2 report), clipped
to the URDF's effort limits, plus optional sensor noise drawn from the trial seed and
rounded to the sensor quantum. A trial has no outcome a simulator could judge:
:meth:`AirArm.finish` gives ``unknown``.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass

import mujoco
import numpy as np
import numpy.typing as npt

from edgecut._validation import as_finite_array, check_positive
from edgecut.exceptions import InvalidValueError, ShapeError
from edgecut.robot import ArmModel, Pose, RobotState
from edgecut.robot.base import UNKNOWN_OUTCOME

__all__ = ["AirArm", "AirOutcome"]


@dataclass(frozen=True)
class AirOutcome:
    """How a trial in the air ended: ``unknown`` at its end, or ``aborted``.

    Attributes:
        kind: ``"unknown"`` (nothing to judge: there is no fruit) or ``"aborted"``.
        time: Time of the end [s since reset].
        reason: One sentence.
    """

    kind: str
    time: float
    reason: str

    @property
    def success(self) -> bool:
        """Always ``False``: nothing in the air succeeds."""
        return False


class AirArm:
    r"""An arm model simulated alone under gravity, following joint targets (no fruit).

    Args:
        arm: The arm's kinematic model (its MuJoCo model is copied for the physics; the
            arm model itself stays the controller's, for IK).
        control_dt: Control period: the time one :meth:`step` advances [s].
        start: (n_joints,) joint positions at reset [rad]; default the arm's posture.
        bandwidth: Servo bandwidth :math:`f` [Hz], > 0.
        damping_ratio: Servo damping ratio :math:`\zeta`, > 0.
        timestep: Physics time step [s], > 0, at most ``control_dt``; ``control_dt`` must
            be a whole number of steps.
        noise_std: Standard deviation of the effort sensor's noise [N·m], >= 0.
        quantum: Effort sensor resolution [N·m], >= 0 (0: not rounded).

    Raises:
        InvalidValueError: If a number is out of range or the arm's model has a moving
            body without mass (the physics needs the URDF's inertias).
        ShapeError: If ``start`` has the wrong length.
    """

    has_ground_truth = False
    truth = None

    def __init__(
        self,
        arm: ArmModel,
        control_dt: float,
        *,
        start: npt.ArrayLike | None = None,
        bandwidth: float = 8.0,
        damping_ratio: float = 1.0,
        timestep: float = 1e-3,
        noise_std: float = 0.0,
        quantum: float = 0.0,
    ) -> None:
        if not isinstance(arm, ArmModel):
            raise InvalidValueError(f"arm must be an ArmModel; got {type(arm).__name__}")
        check_positive(control_dt, "control_dt")
        check_positive(bandwidth, "bandwidth")
        check_positive(damping_ratio, "damping_ratio")
        check_positive(timestep, "timestep")
        for name, value in (("noise_std", noise_std), ("quantum", quantum)):
            if not (math.isfinite(value) and value >= 0.0):
                raise InvalidValueError(f"{name} must be a finite number >= 0; got {value!r}")
        substeps = control_dt / timestep
        if timestep > control_dt or abs(substeps - round(substeps)) > 1e-6:
            raise InvalidValueError(
                f"control_dt ({control_dt:g} s) must be a whole number of timesteps "
                f"({timestep:g} s)"
            )
        self.arm = arm
        self.control_dt = float(control_dt)
        self._substeps = int(round(substeps))
        self.model = copy.deepcopy(arm.model)
        self.model.opt.timestep = float(timestep)
        self.data = mujoco.MjData(self.model)
        self._qadr = np.asarray(arm.qpos_indices)
        self._dadr = np.asarray(arm.dof_indices)
        n = arm.n_joints
        q0 = arm.posture if start is None else as_finite_array(start, "start")
        if q0.shape != (n,):
            raise ShapeError(f"start must have shape ({n},), one per joint; got {q0.shape}")
        self._q0 = np.clip(q0, arm.lower, arm.upper)
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[self._qadr] = self._q0
        mujoco.mj_forward(self.model, self.data)
        full = np.zeros((self.model.nv, self.model.nv))
        mujoco.mj_fullM(self.model, self.data, full)
        inertia = np.diag(full)[self._dadr]
        if np.any(inertia <= 0.0):
            got = dict(zip(arm.joint_names, inertia.tolist(), strict=True))
            raise InvalidValueError(
                "the arm model must give every joint an inertia > 0 (the URDF's <inertial> "
                f"of the links it moves); got {got}"
            )
        w = 2.0 * math.pi * float(bandwidth)
        self._kp = inertia * w * w
        self._kd = inertia * 2.0 * float(damping_ratio) * w
        self._limit = np.asarray(arm.effort_limit, dtype=np.float64)
        self._noise_std = float(noise_std)
        self._quantum = float(quantum)
        self._seed: int | None = None
        self.outcome: AirOutcome | None = None
        self._stamp = 0
        self._tau = np.zeros(n)
        self._rng = np.random.default_rng(0)

    # ------------------------------------------------------------------ Robot protocol
    def reset(self, *, seed: int | None = None) -> RobotState:
        """Start a trial at the start posture, at rest, holding it against gravity.

        Args:
            seed: Trial seed (the sensor noise's); ``None`` draws one from the OS.
        """
        if seed is None:
            seed = int(np.random.SeedSequence().entropy % (2**63))  # type: ignore[operator]
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise InvalidValueError(f"seed must be a non-negative int; got {seed!r}")
        self._seed = int(seed)
        self._rng = np.random.default_rng(np.random.SeedSequence(int(seed)))
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        d.qpos[self._qadr] = self._q0
        mujoco.mj_forward(m, d)
        self._tau = np.clip(d.qfrc_bias[self._dadr], -self._limit, self._limit)
        self.outcome = None
        self._stamp = 0
        return self._state()

    def step(self, q_target: npt.ArrayLike) -> RobotState:
        """Follow (n_joints,) joint targets [rad] for one control period; report.

        Targets beyond the joint limits are clipped to them.

        Raises:
            ShapeError: If ``q_target`` does not have one value per joint.
            InvalidValueError: If it is not finite.
        """
        n = self.arm.n_joints
        target = as_finite_array(q_target, "q_target")
        if target.shape != (n,):
            raise ShapeError(f"q_target must have shape ({n},); got shape {target.shape}")
        target = np.clip(target, self.arm.lower, self.arm.upper)
        m, d = self.model, self.data
        qa, da = self._qadr, self._dadr
        for _ in range(self._substeps):
            mujoco.mj_step1(m, d)
            tau = d.qfrc_bias[da] + self._kp * (target - d.qpos[qa]) - self._kd * d.qvel[da]
            self._tau = np.clip(tau, -self._limit, self._limit)
            d.qfrc_applied[da] = self._tau
            mujoco.mj_step2(m, d)
        if not (np.all(np.isfinite(d.qpos[qa])) and np.all(np.isfinite(d.qvel[da]))):
            raise InvalidValueError(
                "the arm's physics diverged (a joint position or velocity is not finite): "
                "lower bandwidth or timestep"
            )
        self._stamp += 1
        return self._state()

    def finish(self, goal: Pose) -> AirOutcome:
        """End the trial: ``unknown`` (an arm in the air cuts nothing a simulator could judge)."""
        if self.outcome is None:
            self.outcome = AirOutcome(
                UNKNOWN_OUTCOME, float(self.data.time), "the arm in the air cut no fruit"
            )
        return self.outcome

    def abort(self, reason: str) -> AirOutcome:
        """End the trial early for a reason of the caller's."""
        if self.outcome is None:
            self.outcome = AirOutcome("aborted", float(self.data.time), str(reason))
        return self.outcome

    @property
    def terminated(self) -> bool:
        """Always ``False``: nothing in the air ends a trial early."""
        return False

    @property
    def seed(self) -> int | None:
        """The seed of the current trial."""
        return self._seed

    def _state(self) -> RobotState:
        effort = self._tau.copy()
        if self._noise_std > 0.0:
            effort += self._noise_std * self._rng.standard_normal(effort.shape[0])
        if self._quantum > 0.0:
            effort = np.round(effort / self._quantum) * self._quantum
        q = self.data.qpos[self._qadr].copy()
        return RobotState(
            float(self.data.time),
            q,
            self.data.qvel[self._dadr].copy(),
            effort,
            self.arm.fk(q),
            self._stamp,
        )
