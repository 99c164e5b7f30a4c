"""A trial's record (:class:`TrialRecord`): its label, when its failure began, the recorder."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from edgecut.media import MEDIUM_NAMES
from edgecut.robot import RobotState, StateBlock
from edgecut.robot.base import UNKNOWN_OUTCOME

__all__ = [
    "EARLY_FAILURE_S",
    "TrialRecord",
    "failure_onset",
    "is_early_failure",
    "label_of",
    "Recorder",
]


@dataclass
class TrialRecord:
    """Everything one trial produced, per control tick and per snapshot.

    Attributes:
        seed: The trial seed.
        mode: ``"paper"`` or ``"continuous"``.
        controller: Name of the controller (``"open_loop"`` without one).
        t: (N,) tick times (s).
        q: (N, n_joints) measured joint positions (rad).
        dq: (N, n_joints) measured joint velocities (rad/s).
        effort: (N, n_joints) reported joint efforts (N·m).
        q_target: (N, n_joints) joint targets sent (rad).
        nominal: (N, 7) the DMP's nominal tool pose.
        commanded: (N, 7) the corrected tool pose sent to IK.
        tool: (N, 7) the measured tool pose.
        offset: (N, 3) the correction (m).
        belief: (N,) Pr(peel) used at each tick (NaN in open loop).
        snapshot_ticks: (24,) tick index of each snapshot (-1 where the trial ended first).
        snapshots: (24, n_joints) efforts at the snapshots (NaN where missing).
        outcome: Outcome kind.
        outcome_time: Time of the decisive event (s).
        reason: Why.
        label: The paper's per-trial label (:func:`label_of`): ``"peel"`` for a trial that
            cut into the peel, ``"pulp"`` otherwise.
        truth: Per-tick ground truth (simulation only): ``medium`` (N,) codes,
            ``peel_depth``, ``pulp_margin``, ``max_force`` (N,), ``force`` (N, 3),
            ``edge`` (N, 3).
        events: Interventions and anomalies, each a dict with ``t`` and ``what``.
        config_hash: Hash of the scenario the trial ran in.
        fruit_index: In a fruit session (``[fruit] segments_per_fruit`` > 1), the index of
            the trial's fruit in its campaign; ``None`` for a fresh fruit per trial.
        segment_index: In a fruit session, which of the fruit's segments the trial cut
            (0 first); ``None`` otherwise.
        fruit_seed: In a fruit session, the seed the fruit was drawn from (``seed`` seeds
            the segment's own draws); ``None`` otherwise.
        memory: In a fruit session with a controller that remembers the fruit
            (:class:`~edgecut.trial.controller.Remembering`), its memory after this
            segment (a JSON object): what the fruit's next segment starts from, and what a
            resumed campaign reads back; ``None`` otherwise.
    """

    seed: int
    mode: str
    controller: str
    t: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    effort: np.ndarray
    q_target: np.ndarray
    nominal: np.ndarray
    commanded: np.ndarray
    tool: np.ndarray
    offset: np.ndarray
    belief: np.ndarray
    snapshot_ticks: np.ndarray
    snapshots: np.ndarray
    outcome: str
    outcome_time: float
    reason: str
    label: str
    truth: dict[str, np.ndarray] = field(default_factory=dict)
    events: list[dict[str, Any]] = field(default_factory=list)
    config_hash: str = ""
    fruit_index: int | None = None
    segment_index: int | None = None
    fruit_seed: int | None = None
    memory: dict[str, Any] | None = None

    @property
    def success(self) -> bool:
        """Whether the trial succeeded."""
        return self.outcome == "success"

    @property
    def n_ticks(self) -> int:
        """Number of recorded control ticks."""
        return int(len(self.t))


def label_of(outcome: str) -> str:
    """The paper's trial label: "peel" for a trial that cut into the peel, else "pulp".

    The paper labels every snapshot of a trial by its outcome: successful executions ("cut
    through the flesh") against failed ones ("cut into the peel"). A torn segment is a
    failure with the blade in the pulp, so it is labelled "pulp"; a trial aborted by a
    safety stop is labelled "peel" (the blade was held or forced). A trial whose outcome
    nobody knows (:data:`~edgecut.robot.base.UNKNOWN_OUTCOME`, a real arm's before a person
    labels it) has no label: "unknown".
    """
    if outcome == UNKNOWN_OUTCOME:
        return UNKNOWN_OUTCOME
    return "pulp" if outcome in ("success", "segment_torn") else "peel"


EARLY_FAILURE_S = 1.0
"""A failure is "early" when it began before this time (s) of the 5 s path: the paper's
closed-loop failures all "entered the peel at the start of the cut and propagated deeply
before the peel could be classified" (Straižys, Burke, Ramamoorthy, "Online DMP
adaptation")."""


def failure_onset(record: TrialRecord) -> float:
    """When the trial's failure began (s): the entry into the peel that held the blade.

    For a trial that ended ``stuck_in_peel`` with its ground truth recorded, the first tick
    of the last unbroken run of ticks, at or before the outcome, in which the edge was in
    the peel (``truth["peel_depth"] > 0``). Under the instant hold that is the entry a few
    ticks before the hold; under a hold that builds, or one that lets the blade go again
    (docs/simulator.md, the hold's mechanisms), the outcome comes seconds after the entry
    that caused it, and its ``outcome_time`` says when the failure was declared, not when
    it began. A run broken by a tick out of the peel starts again after it, so a blade that
    left the peel for a tick while still held counts from its re-entry (a later time: the
    early count is, if anything, too low). Any other outcome, or a record without ground
    truth (a real arm's), gives ``outcome_time``.
    """
    t_out = float(record.outcome_time)
    depth = record.truth.get("peel_depth") if record.outcome == "stuck_in_peel" else None
    if depth is None or len(depth) == 0 or len(record.t) != len(depth):
        return t_out
    n = int(np.searchsorted(record.t, t_out, side="right"))
    inside = np.asarray(depth[:n]) > 0.0
    hits = np.flatnonzero(inside)
    if hits.size == 0:
        return t_out
    last = int(hits[-1])
    outside = np.flatnonzero(~inside[: last + 1])
    start = int(outside[-1]) + 1 if outside.size else 0
    return min(float(record.t[start]), t_out)


def is_early_failure(record: TrialRecord) -> bool:
    """Whether the trial failed, and its failure began before :data:`EARLY_FAILURE_S`."""
    return not record.success and failure_onset(record) < EARLY_FAILURE_S


class Recorder:
    """Preallocated per-tick arrays of one trial (the loop's; not public API)."""

    def __init__(self, capacity: int, n_joints: int = 7) -> None:
        self.n = 0
        self.cap = capacity
        self.t = np.zeros(capacity)
        self.q = np.zeros((capacity, n_joints))
        self.dq = np.zeros((capacity, n_joints))
        self.effort = np.zeros((capacity, n_joints))
        self.q_target = np.zeros((capacity, n_joints))
        self.nominal = np.zeros((capacity, 7))
        self.commanded = np.zeros((capacity, 7))
        self.tool = np.zeros((capacity, 7))
        self.offset = np.zeros((capacity, 3))
        self.belief = np.full(capacity, np.nan)
        self.medium = np.zeros(capacity, dtype=np.int8)
        self.peel_depth = np.zeros(capacity)
        self.pulp_margin = np.zeros(capacity)
        self.max_force = np.zeros(capacity)
        self.force = np.zeros((capacity, 3))
        self.edge = np.zeros((capacity, 3))
        self.has_truth = False

    def add(
        self,
        state: RobotState,
        q_target: np.ndarray,
        nominal: np.ndarray,
        commanded: np.ndarray,
        offset: np.ndarray,
        belief: float,
        truth: Any,
    ) -> None:
        """One tick: the state, what was sent, and the ground truth if the robot has it."""
        i = self.n
        self.t[i] = state.t
        self.q[i] = state.q
        self.dq[i] = state.dq
        self.effort[i] = state.effort
        self.q_target[i] = q_target
        self.nominal[i] = nominal
        self.commanded[i] = commanded
        self.tool[i] = state.tool_pose.as_array()
        self.offset[i] = offset
        self.belief[i] = belief
        if truth is not None:
            self.has_truth = True
            self.medium[i] = MEDIUM_NAMES.index(truth.medium)
            self.peel_depth[i] = truth.peel_depth
            self.pulp_margin[i] = truth.pulp_margin
            self.max_force[i] = truth.max_force
            self.force[i] = truth.force
            self.edge[i] = truth.edge_position
        self.n += 1

    def add_block(self, block: StateBlock, rows: list[Any], belief: float) -> None:
        """The ticks of ``block``, with their planned (target, nominal, commanded, offset)."""
        i, r = self.n, len(block)
        k = i + r
        self.t[i:k] = block.t
        self.q[i:k] = block.q
        self.dq[i:k] = block.dq
        self.effort[i:k] = block.effort
        self.tool[i:k] = block.tool
        for name, j in (("q_target", 0), ("nominal", 1), ("commanded", 2), ("offset", 3)):
            getattr(self, name)[i:k] = [row[j] for row in rows]
        self.belief[i:k] = belief
        truth = block.truth
        if truth is not None:
            self.has_truth = True
            for name in ("medium", "peel_depth", "pulp_margin", "max_force", "force", "edge"):
                getattr(self, name)[i:k] = truth[name]
        self.n = k

    def arrays(self) -> dict[str, Any]:
        """Copies of the recorded ticks, the fields of :class:`TrialRecord` they fill."""
        n = self.n
        out: dict[str, Any] = {
            k: getattr(self, k)[:n].copy()
            for k in ("t", "q", "dq", "effort", "q_target", "nominal", "commanded", "tool")
        }
        out["offset"] = self.offset[:n].copy()
        out["belief"] = self.belief[:n].copy()
        out["truth"] = (
            {
                k: getattr(self, k)[:n].copy()
                for k in ("medium", "peel_depth", "pulp_margin", "max_force", "force", "edge")
            }
            if self.has_truth
            else {}
        )
        return out
