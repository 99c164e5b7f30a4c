"""The Gymnasium environment :class:`ScoopEnv` (``edgecut/Scoop-v0``): one decision a step.

An episode is one trial of :func:`edgecut.trial.trial_steps`, the generator
:func:`~edgecut.trial.run_trial` drives: the same DMP, inverse kinematics, simulator
(:class:`~edgecut.sim.CuttingEnv`) and record. Where ``run_trial`` would ask a controller for
its correction, the environment returns an observation and waits for the agent's action,
which an :class:`~edgecut.gym.correction.ActionCorrection` turns into the offset. An episode
whose actions are what a controller would have computed gives that controller's trial record
(``tests/test_gym.py``). docs/gym.md lists the observation, action, reward and options.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces

from edgecut.config import Scenario, load_scenario
from edgecut.control.force import jacobian_force_estimate
from edgecut.control.observation import OBSERVATION_NAMES, observation_bounds, observe
from edgecut.control.registry import scenario_radial
from edgecut.control.schedules import (
    GainSchedule,
    RadialSchedule,
    SideNormalSchedule,
    TwoPhaseSchedule,
)
from edgecut.dmp import CartesianDMP
from edgecut.exceptions import InvalidValueError, StateError
from edgecut.gym.correction import ActionCorrection, ActionKind
from edgecut.medium import MediumClassifier
from edgecut.robot import Pose, RobotState
from edgecut.robot.knife import PARING_KNIFE
from edgecut.robot.pr2 import pr2_right_arm
from edgecut.sim import CuttingEnv
from edgecut.trial import N_SNAPSHOTS, Decision, Mode, TrialRecord, TrialSteps, trial_steps

__all__ = ["DIRECTIONS", "OBSERVATION_NAMES", "OUTCOMES", "ScoopEnv"]


OUTCOMES = ("success", "stuck_in_peel", "segment_torn", "aborted")
"""The outcome kinds a trial ends in, the keys of ``rewards``."""

DIRECTIONS = ("paper", "radial", "side_normal")
"""The gain schedules: the paper's two axes, the boundary normal, the knife's side normal."""


def _scenario(scenario: Scenario | str | Path | None) -> Scenario:
    if scenario is None:
        return Scenario.default()
    if isinstance(scenario, Scenario):
        return scenario
    if isinstance(scenario, (str, Path)):
        return load_scenario(scenario)
    raise InvalidValueError(
        "scenario must be a Scenario, a scenario file's path or None; got "
        f"{type(scenario).__name__}"
    )


def _classifier(classifier: Any) -> Any:
    if classifier is None or callable(getattr(classifier, "proba_one", None)):
        return classifier
    if isinstance(classifier, Mapping):
        return MediumClassifier.from_dict(classifier)
    if isinstance(classifier, (str, Path)):
        return MediumClassifier.load(classifier)
    raise InvalidValueError(
        "classifier must be a model file's path, MediumClassifier.to_dict(), an object with "
        f"proba_one(effort, time_index), or None; got {type(classifier).__name__}"
    )


def _rewards(rewards: Mapping[str, float] | None) -> dict[str, float]:
    out = {kind: 0.0 for kind in OUTCOMES}
    out["success"] = 1.0
    for kind, value in (rewards or {}).items():
        if kind not in OUTCOMES:
            raise InvalidValueError(
                f"rewards: {kind!r} is no outcome; the outcomes are {', '.join(OUTCOMES)}"
            )
        if (
            isinstance(value, bool)
            or not isinstance(value, (int, float))
            or not math.isfinite(value)
        ):
            raise InvalidValueError(f"rewards[{kind!r}] must be a finite number; got {value!r}")
        out[kind] = float(value)
    return out


def make_schedule(
    scenario: Scenario, direction: str = "paper", gain: float = 0.01, switch: float = 0.5
) -> GainSchedule:
    """The gain schedule ``direction`` on ``scenario``, as the named controllers build it.

    Raises:
        InvalidValueError: If ``direction`` is not one of :data:`DIRECTIONS`.
    """
    if direction == "paper":
        toward_center = -np.asarray(scenario_radial(scenario))
        return TwoPhaseSchedule.paper(toward_center.tolist(), gain=gain, switch=switch)
    if direction == "radial":
        return RadialSchedule(
            list(scenario.fruit.center), gain=gain, tool_point=PARING_KNIFE.edge_mid_in_tool
        )
    if direction == "side_normal":
        return SideNormalSchedule(gain=gain)
    raise InvalidValueError(f"direction must be one of {', '.join(DIRECTIONS)}; got {direction!r}")


class ScoopEnv(gymnasium.Env[np.ndarray, np.ndarray]):
    """Scooping a segment: one trial per episode, one correction per step (docs/gym.md).

    Args:
        scenario: The scenario (a :class:`~edgecut.config.Scenario` or a TOML file's path);
            ``None`` for the paper's.
        mode: ``"paper"``: one step per segment (23 per trial: the corrections at the ends
            of segments 1-23; the 24th ends the path); ``"continuous"``: one step per tick.
        action: ``"schedule"`` (one number along the schedule's direction) or ``"vector"``.
        direction: The schedule: ``"paper"``, ``"radial"`` or ``"side_normal"``.
        gain: The gain ``g`` (m): the largest offset.
        switch: Path phase of the paper schedule's switch from the first axis to the second.
        classifier: A classifier whose Pr(peel) the observation's ``belief`` holds (and the
            record records): a model file's path, its JSON dict, or any object with
            ``proba_one(effort, time_index)``; ``None``: ``belief`` is 0.5, NaN in the record.
        rewards: Reward per outcome kind at the episode's end (default 1 for ``success``,
            0 for the others); the steps before it give 0.
        dmp: A fitted :class:`~edgecut.dmp.CartesianDMP`'s ``to_dict()``; ``None`` fits the
            scenario's nominal DMP to its scripted demonstration (as
            :meth:`edgecut.campaign.TrialSpec.from_scenario` does).
        settle: Time (s) the goal is held after the path (:func:`~edgecut.trial.run_trial`).
        ik_iterations: IK iterations per tick.
        render_mode: Only ``None`` (the simulator's stills are :mod:`edgecut.sim.render`'s).

    Raises:
        InvalidValueError: On an unknown mode, action, direction, outcome or render mode, or
            a gain outside (0, 0.05] m.
        ConfigError: If the scenario file cannot be loaded.
        ModelFileError: If the classifier's file is not a model.
    """

    metadata: dict[str, Any] = {"render_modes": []}

    def __init__(
        self,
        scenario: Scenario | str | Path | None = None,
        *,
        mode: Mode = "paper",
        action: ActionKind = "schedule",
        direction: str = "paper",
        gain: float = 0.01,
        switch: float = 0.5,
        classifier: Any = None,
        rewards: Mapping[str, float] | None = None,
        dmp: Mapping[str, Any] | None = None,
        settle: float = 0.2,
        ik_iterations: int = 2,
        render_mode: str | None = None,
    ) -> None:
        if mode not in ("paper", "continuous"):
            raise InvalidValueError(f"mode must be 'paper' or 'continuous'; got {mode!r}")
        if render_mode is not None:
            raise InvalidValueError(f"render_mode must be None (no rendering); got {render_mode!r}")
        if isinstance(gain, bool) or not isinstance(gain, (int, float)) or not 0.0 < gain <= 0.05:
            raise InvalidValueError(f"gain must be in (0, 0.05] m; got {gain!r}")
        self.scenario = _scenario(scenario)
        self.mode: Mode = mode
        self.render_mode = render_mode
        self.rewards = _rewards(rewards)
        self.classifier = _classifier(classifier)
        self.robot = CuttingEnv(self.scenario)
        if dmp is None:
            demo = self.robot.demonstration()
            nominal = CartesianDMP(**self.scenario.nominal.model_dump())
            self.dmp = nominal.fit(demo.t, demo.poses)
        else:
            self.dmp = CartesianDMP.from_dict(dmp)
        self.correction = ActionCorrection(
            make_schedule(self.scenario, direction, float(gain), switch), action
        )
        self.direction = direction
        self.settle = float(settle)
        self.ik_iterations = int(ik_iterations)
        # The contact-aware controllers' force estimate, on its own arm model (its Jacobian
        # uses its own MjData, never the simulator's).
        self._force = jacobian_force_estimate(pr2_right_arm())
        self._n_path = int(math.ceil(float(self.dmp.tau_) / self.robot.control_dt - 1e-9))
        low, high = observation_bounds(self.robot.arm.effort_limit)
        self._low, self._high = low, high
        self.observation_space = spaces.Box(low, high, dtype=np.float64)
        self.action_space = spaces.Box(-1.0, 1.0, self.correction.shape, dtype=np.float64)
        self._steps: TrialSteps | None = None
        self._decision: Decision | None = None
        self._final: tuple[np.ndarray, dict[str, Any]] | None = None
        self._obs = np.zeros(len(OBSERVATION_NAMES))
        self._belief = math.nan
        self._pending_end = False
        self._direction: np.ndarray | None = None
        self.record: TrialRecord | None = None
        """The record of the last episode that ended (``None`` before)."""
        self.trial_seed: int | None = None
        """The trial seed of the current episode."""

    # ---------------------------------------------------------------- the observation
    def _observe(self, decision: Decision) -> np.ndarray:
        time_index, phase, state, nominal = decision
        d = self.correction.direction(phase, state, nominal)
        self._direction = d
        force = self._force(state)
        contact = float(force @ d)
        if self.classifier is None:
            self._belief = math.nan
            belief = 0.5
        else:
            belief = self._belief = float(self.classifier.proba_one(state.effort, time_index))
        return observe(
            state.effort,
            time_index,
            phase,
            self.correction.offset,
            self.correction.schedule.gain,
            d,
            contact,
            belief,
            self._low,
            self._high,
        )

    def _info(self, decision: Decision) -> dict[str, Any]:
        return {
            "trial_seed": self.trial_seed,
            "t": float(decision.state.t),
            "time_index": int(decision.time_index),
            "phase": float(decision.phase),
        }

    def _end(self, record: TrialRecord) -> tuple[np.ndarray, float, dict[str, Any]]:
        """The last observation (at the trial's last tick), the reward and the info."""
        self.record = record
        self._steps = self._decision = None
        n = record.n_ticks
        state = RobotState(
            float(record.t[-1]),
            record.q[-1],
            record.dq[-1],
            record.effort[-1],
            Pose.from_array(record.tool[-1]),
            n - 1,
        )
        taken = int(np.count_nonzero(record.snapshot_ticks >= 0))
        last = Decision(
            min(taken, N_SNAPSHOTS - 1),
            min(n - 1, self._n_path) / self._n_path,
            state,
            record.nominal[-1],
        )
        obs = self._observe(last)
        info = {
            **self._info(last),
            "outcome": record.outcome,
            "reason": record.reason,
            "success": record.success,
            "n_ticks": n,
        }
        self._final = (obs, info)
        return obs.copy(), self.rewards[record.outcome], dict(info)

    # ---------------------------------------------------------------- the Env API
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Start a trial and run it to its first decision.

        Args:
            seed: Seeds :attr:`np_random` and is the trial seed, so ``reset(seed=s)`` is
                ``run_trial(..., seed=s)``'s fruit; ``None`` draws the trial seed from
                :attr:`np_random`.
            options: ``{"trial_seed": s}`` runs trial seed ``s`` without reseeding.

        Returns:
            The observation at the first decision (or at the trial's end, if it ended before
            one: then the first step ends the episode) and the info.
        """
        super().reset(seed=seed)
        options = dict(options or {})
        trial_seed = options.pop("trial_seed", None)
        if options:
            raise InvalidValueError(
                f"options may hold 'trial_seed' only; got {', '.join(map(repr, options))}"
            )
        if trial_seed is None:
            trial_seed = seed if seed is not None else int(self.np_random.integers(2**63 - 1))
        if isinstance(trial_seed, bool) or not isinstance(trial_seed, (int, np.integer)):
            raise InvalidValueError(f"trial_seed must be a non-negative int; got {trial_seed!r}")
        self.close()
        self.trial_seed = int(trial_seed)
        self._final = None
        self._steps = trial_steps(
            self.robot,
            self.dmp,
            self.correction,
            seed=self.trial_seed,
            mode=self.mode,
            settle=self.settle,
            ik_iterations=self.ik_iterations,
            controller_name=f"gym-{self.correction.action}",
        )
        got = self._advance(None)
        if isinstance(got, TrialRecord):  # it failed in its first segment
            obs, _, info = self._end(got)
            self._pending_end = True
            return obs, info
        self._pending_end = False
        self._decision = got
        self._obs = self._observe(got)
        return self._obs.copy(), self._info(got)

    def _advance(self, answer: tuple[np.ndarray, float] | None) -> Decision | TrialRecord:
        """Run the trial to its next decision (the record if it ends first).

        The loop asks for a correction at the tick a trial fails too, and then ends whatever
        the answer; the agent is not asked that one (the correction is held).
        """
        assert self._steps is not None
        try:
            decision = next(self._steps) if answer is None else self._steps.send(answer)
            while getattr(self.robot, "terminated", False):
                decision = self._steps.send((self.correction.offset.copy(), self._belief))
        except StopIteration as done:
            record: TrialRecord = done.value
            return record
        return decision

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Apply the correction ``action`` and run the trial to its next decision or its end.

        A step after the episode's end repeats its last observation with reward 0 (so a
        vector environment without autoreset can step every copy until all have ended).

        Returns:
            ``(observation, reward, terminated, truncated, info)``: the reward is
            ``rewards[outcome]`` at the end, 0 before; ``terminated`` when the trial has
            ended; ``truncated`` is always False (a trial's length is bounded by its path).
        """
        if self._final is not None and self._steps is None:
            obs, info = self._final
            if self._pending_end:  # the trial ended before its first decision
                self._pending_end = False
                assert self.record is not None
                return obs.copy(), self.rewards[self.record.outcome], True, False, dict(info)
            return obs.copy(), 0.0, True, False, dict(info)
        if self._steps is None or self._decision is None:
            raise StateError("step() called before reset(): reset the environment first")
        decision = self._decision
        self.correction.act(action, self._belief, float(decision.state.t), self._direction)
        got = self._advance(self.correction.correct(*decision))
        if isinstance(got, TrialRecord):
            obs, reward, info = self._end(got)
            return obs, reward, True, False, info
        self._decision = got
        self._obs = self._observe(got)
        return self._obs.copy(), 0.0, False, False, self._info(got)

    def close(self) -> None:
        """Drop the trial in progress, if any."""
        if self._steps is not None:
            self._steps.close()
        self._steps = self._decision = None
        self._final = None
