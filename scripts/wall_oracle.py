"""A yardstick for a probe: ``robust`` kept off the segment's true wall, as a perfect probe would.

What a deliberate touch with the flat measures is how far the blade is from the peel's wall,
sideways (``scripts/flat_probe.py``). This runs ``robust`` on the segments of an ``edgecut
ablation --segments-per-fruit K`` run with what no probe can give: at each of its decisions,
the law's offset along its direction is kept at least at the **true wall plus ``margin``**
over the ticks the decision governs (the next ``look`` ticks: in paper mode a decision's
offset is ramped in over the following segment of the path, so it must hold for two), never
above the law's own limit (its gain, and its end-of-path cap, which keeps the edge within
the goal tolerance: :func:`edgecut.control.probe.offset_limit`). The wall at a tick is the
offset along the nominal pose's side normal (the correction's direction: ``robust``'s is the
side normal to 1e-2 on world-01) at which the edge sample nearest the peel is ``margin``
inside the pulp, found by bisection on the fruit's own geometry (the undeformed boundary, as
:mod:`edgecut.sim.bound`'s).

Two sources of the wall:

* ``this``: the segment's own (a probe that measured this segment everywhere, exactly);
* ``earlier``: the mean of the true walls of the fruit's earlier segments, tick by tick
  (a memory of perfect probes on the segments already cut; a fruit's first segment is
  ``robust``'s);
* ``nominal``: the wall of the scenario's **nominal** fruit (its sphere, at its centre and
  mean radius, no irregularity) along this segment's nominal path: what any controller
  knows before it touches anything, no ground truth; a floor a real controller may use;
* ``anchored``: the nominal wall's shape moved onto the segment's true wall at decisions
  6 and 12, from each on (:func:`anchored`): perfect touches there, extrapolated along the
  path with the nominal fruit's geometry.

It reads ground truth (the simulator's fruit): a yardstick, not a controller. Its own check
comes first: with the floor off it must give, segment by segment, the outcomes the run
stored for ``robust`` (``--no-check`` skips it).

Prints, per source and margin: the outcomes, the successes on segments 2..K and the
clustered test against the stored ``robust`` over fruits. ``--json`` writes them.

Usage:
    python scripts/wall_oracle.py --config configs/calibrated/world-01.toml
        --run out/k4/world-01 [--margin 0.001,0.002] [--source this,earlier] [--fruits 30]
        [--workers 2] [--json wall.json]
"""

from __future__ import annotations

import argparse
import json
import math
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np

TICK_STRIDE = 3
"""The wall is found at every third tick of the nominal path (the floor's look-ahead takes
the largest over them)."""


def edge_depth_at(env: Any, pose: np.ndarray, shift: np.ndarray, fruit: Any = None) -> float:
    """Signed depth (m) of the edge sample nearest the peel, the edge moved by ``shift``.

    Positive in the peel, negative in the pulp; samples in the air count for nothing, and an
    edge wholly in the air (moved out through the rind) is ``+inf``, past the peel. The
    tissue law's samples, on the fruit's undeformed geometry (``fruit``, default the
    segment's own, ``env.fruit``).
    """
    from edgecut.robot import Pose
    from edgecut.sim.fruit import AIR

    fruit = env.fruit if fruit is None else fruit
    p = Pose.from_array(pose)
    rot = p.matrix
    mid = p.position + rot @ env.knife.edge_mid_in_tool + shift
    k = int(env.tissue.n_samples)
    spread = np.linspace(-0.5, 0.5, k) if k > 1 else np.zeros(1)
    length = min(fruit.edge_length(mid), float(env.tissue.blade_length))
    medium, depth = fruit.locate(mid + spread[:, None] * length * rot[:, 0])
    if np.all(medium == AIR):
        return math.inf
    return float(np.where(medium == AIR, -np.inf, depth).max())


def wall_offset(env: Any, pose: np.ndarray, margin: float, gain: float, fruit: Any = None) -> float:
    """The offset (m) along ``pose``'s side normal at which the edge is ``margin`` off the peel.

    The side normal (the tool's y axis) points toward the fruit's centre here, so the depth
    falls as the offset grows; bisection on ``[-gain, gain]``, clipped to it.
    """
    from edgecut.robot import Pose

    n = Pose.from_array(pose).matrix[:, 1]
    lo, hi = -gain, gain
    if edge_depth_at(env, pose, hi * n, fruit) > -margin:
        return hi
    if edge_depth_at(env, pose, lo * n, fruit) <= -margin:
        return lo
    for _ in range(20):  # 20 mm / 2^20: far below a micrometre
        mid = 0.5 * (lo + hi)
        if edge_depth_at(env, pose, mid * n, fruit) > -margin:
            lo = mid
        else:
            hi = mid
    return hi


def nominal_path(
    env: Any, dmp_dict: dict[str, Any], seed: int, segment: tuple[int, int] | None = None
) -> Any:
    """The segment's nominal poses (n_path + 1, 7) and its 24 decision ticks."""
    from edgecut.dmp import CartesianDMP
    from edgecut.trial.loop import N_SNAPSHOTS

    state = env.reset(seed=seed) if segment is None else env.reset(seed=seed, segment=segment)
    start = state.tool_pose.as_array()
    dmp = CartesianDMP.from_dict(dmp_dict)
    dmp.reset(start=start)
    n_path = int(math.ceil(float(dmp.tau_) / env.control_dt - 1e-9))
    poses = [start] + [np.asarray(getattr(o, "pose", o)) for o in
                       (dmp.step(env.control_dt) for _ in range(n_path))]  # fmt: skip
    ticks = [min(n_path, int(round((i + 1) * n_path / N_SNAPSHOTS))) for i in range(N_SNAPSHOTS)]
    return np.array(poses), ticks


ANCHORS = (6, 12)
"""The decisions at which ``anchored`` reads the true wall (a perfect touch there)."""


def anchored(nominal: np.ndarray, true: np.ndarray, anchor_ticks: list[int]) -> np.ndarray:
    """The nominal wall's shape, moved to the true wall at each anchor from that anchor on.

    ``nominal`` and ``true`` at every ``TICK_STRIDE``-th tick; before the first anchor the
    result is ``-inf`` (no floor).
    """
    out = np.full(len(nominal), -np.inf)
    for i, tick in enumerate(anchor_ticks):
        a = min(tick // TICK_STRIDE, len(nominal) - 1)
        end = len(nominal) if i + 1 == len(anchor_ticks) else anchor_ticks[i + 1] // TICK_STRIDE
        out[a:end] = nominal[a:end] + (true[a] - nominal[a])
    return out


class WallFloor:
    """``inner`` kept at or above a wall profile (offsets along its direction, per tick)."""

    def __init__(self, inner: Any, look: int = 42) -> None:
        self.inner, self.look = inner, int(look)
        self.profile: np.ndarray | None = None  # at ticks 0, TICK_STRIDE, ...
        self.ticks: list[int] = []

    def __getattr__(self, name: str) -> Any:  # entry offset, abort, events: the inner law's
        return getattr(self.inner, name)

    def reset(self) -> None:
        """The inner law's reset."""
        self.inner.reset()

    def floor(self, time_index: int) -> float:
        """The largest wall over the ticks decision ``time_index`` governs (``-inf``: none)."""
        if self.profile is None or time_index >= len(self.ticks):
            return -math.inf
        j0 = self.ticks[time_index] // TICK_STRIDE
        j1 = (self.ticks[time_index] + self.look) // TICK_STRIDE + 1
        part = self.profile[min(j0, len(self.profile) - 1) : max(j1, j0 + 1)]
        return float(part.max()) if len(part) else -math.inf

    def correct(
        self, time_index: int, phase: float, state: Any, nominal: np.ndarray
    ) -> tuple[np.ndarray, float]:
        """The inner law's correction, raised to the floor along its own direction."""
        from edgecut.control.probe import offset_limit

        offset, p = self.inner.correct(time_index, phase, state, nominal)
        low = self.floor(time_index)
        if low == -math.inf:
            return offset, p
        # Never above the law's own limit where the offset is reached (a segment later).
        low = min(low, offset_limit(self.inner, float(phase) + 1.0 / 24.0))
        d = self.inner.tick_direction
        d = np.asarray(d) if d is not None else self.inner.direction(phase, state, nominal)
        s = float(offset @ d)
        if s < low:
            offset = offset + (low - s) * d
        self.inner.clamp_state(low, math.inf)
        return offset, p


def run_fruits(
    config: str, run_dir: str, fruits: list[int], source: str, margin: float, look: int
) -> list[str]:
    """The outcomes of ``fruits``' segments (fruit by fruit, in order) for one source."""
    from edgecut.campaign import TrialSpec
    from edgecut.config import load_scenario, with_segments_per_fruit
    from edgecut.control import controller_spec
    from edgecut.dmp import CartesianDMP
    from edgecut.protocol.ablation import controller_factory
    from edgecut.protocol.paper import stage_seed
    from edgecut.seeding import trial_session
    from edgecut.sim import CuttingEnv
    from edgecut.trial import run_trial

    table = json.loads((Path(run_dir) / "ablation.json").read_text())
    k = int(table["segments_per_fruit"])
    sc = with_segments_per_fruit(load_scenario(config), k)
    classifier = json.loads((Path(run_dir) / "protocol" / "classifier.json").read_text())
    dmp_dict = TrialSpec.from_scenario(sc).dmp_dict
    env = CuttingEnv(sc)
    dmp = CartesianDMP.from_dict(dmp_dict)
    ctl = WallFloor(controller_factory("robust", classifier, sc)(), look=look)
    gain = float(ctl.inner.schedule.gain)
    campaign = TrialSpec(sc, dmp_dict, None, seed=stage_seed(int(table["seed"]), "paired"))
    outcomes = []
    for fruit in fruits:
        walls: list[np.ndarray] = []
        for segment_index in range(k):
            seed, segment = trial_session(campaign.campaign_seed, k, fruit * k + segment_index)
            poses, ticks = nominal_path(env, dmp_dict, seed, segment)
            own = None
            if source in ("this", "earlier", "anchored"):
                own = np.array(
                    [wall_offset(env, poses[j], margin, gain) for j in
                     range(0, len(poses), TICK_STRIDE)]
                )  # fmt: skip
            if source in ("nominal", "anchored"):
                ctl.profile = np.array(
                    [wall_offset(env, poses[j], margin, gain, env.nominal_fruit) for j in
                     range(0, len(poses), TICK_STRIDE)]
                )  # fmt: skip
                if source == "anchored" and own is not None:
                    ctl.profile = anchored(ctl.profile, own, [ticks[a] for a in ANCHORS])
            elif source == "this":
                ctl.profile = own
            elif source == "earlier":
                ctl.profile = None if not walls else np.mean(walls, axis=0)
            else:
                ctl.profile = None
            ctl.ticks = ticks
            rec = run_trial(
                env, dmp, ctl, seed=seed, mode=controller_spec("robust").mode,
                settle=campaign.settle, ik_iterations=campaign.ik_iterations,
                posture_gain=campaign.posture_gain, controller_name="wall_oracle",
                segment=segment,
            )  # fmt: skip
            outcomes.append(rec.outcome)
            if own is not None and source == "earlier":
                walls.append(own)
    return outcomes


def run(
    config: Path,
    run_dir: Path,
    sources: list[str],
    margins: list[float],
    fruits: int | None,
    check: bool,
    workers: int,
    look: int,
) -> dict[str, Any]:
    """Every source and margin on the run's segments; the check first (module docstring)."""
    from _yardstick import against_robust, read_run, versus_text
    from joblib import Parallel, delayed

    table, k, n, stored = read_run(run_dir, fruits)

    base_outcomes = [stored[(i // k, i % k)] for i in range(n * k)]
    base = np.array([o == "success" for o in base_outcomes], dtype=float)
    clusters = np.arange(n * k) // k
    chunks = [list(range(n))[w::workers] for w in range(workers)]
    chunks = [c for c in chunks if c]

    def outcomes_of(source: str, margin: float) -> list[str]:
        parts = Parallel(n_jobs=len(chunks))(
            delayed(run_fruits)(str(config), str(run_dir), c, source, margin, look) for c in chunks
        )
        by_fruit: dict[int, list[str]] = {}
        for c, part in zip(chunks, parts, strict=True):
            for j, fruit in enumerate(c):
                by_fruit[fruit] = part[j * k : (j + 1) * k]
        return [o for f in range(n) for o in by_fruit[f]]

    out: dict[str, Any] = {"config": str(config), "run": str(run_dir), "fruits": n, "rows": {}}
    if check:
        got = outcomes_of("none", 0.0)
        for i, (a, b) in enumerate(zip(got, base_outcomes, strict=True)):
            if a != b:
                raise SystemExit(
                    f"the yardstick's check failed: with no floor, segment {i} gave {a!r}, "
                    f"the run stored {b!r}"
                )
        print(f"check: with no floor, the run's stored robust outcome on all {n * k} segments")
    print(f"robust: {int(base.sum())} / {n * k} ({dict(Counter(base_outcomes))})", flush=True)
    for source in sources:
        for margin in margins:
            row = {
                "source": source,
                "margin": margin,
                **against_robust(outcomes_of(source, margin), base, clusters, k),
            }
            out["rows"][f"{source}@{margin:g}"] = row
            print(
                f"{source}, margin {margin * 1e3:g} mm: {row['success']} / {n * k} "
                f"({row['outcomes']}); segments 2-{k} {row['later_success']} "
                f"(robust {row['robust_later_success']}); {versus_text(row['versus_robust'])}",
                flush=True,
            )
    return out


def main(argv: list[str] | None = None) -> None:
    """Parse the arguments, run, print (and ``--json``)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", type=Path, required=True, help="The run's scenario file.")
    ap.add_argument("--run", type=Path, required=True, help="The ablation run's folder.")
    ap.add_argument("--margin", default="0.001,0.002", help="Comma-separated margins (m).")
    ap.add_argument("--source", default="this,earlier", help="this, earlier, nominal, anchored.")
    ap.add_argument("--look", type=int, default=42, help="Ticks a decision must hold for.")
    ap.add_argument("--fruits", type=int, default=None, help="Only the first N fruits.")
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--no-check", action="store_true", help="Skip the no-floor check.")
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args(argv)
    from _yardstick import floats, require_run

    margins = floats(args.margin, "--margin", 0.0, 0.01)
    sources = [s for s in args.source.split(",") if s]
    if not sources or any(s not in ("this", "earlier", "nominal", "anchored") for s in sources):
        raise SystemExit(f"--source: expected this, earlier, nominal; got {args.source!r}")
    if args.workers < 1 or args.look < 0:
        raise SystemExit(f"--workers must be >= 1 and --look >= 0; got {args.workers}, {args.look}")
    require_run(args.run)
    result = run(
        args.config, args.run, sources, margins, args.fruits, not args.no_check,
        args.workers, args.look,
    )  # fmt: skip
    if args.json is not None:
        args.json.write_text(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
