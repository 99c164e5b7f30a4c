"""A yardstick for memory: ``robust`` told the fruit's true shared geometry, segment by segment.

What a fruit's segments share that a memory could learn is the fruit: its centre (placed
with the scenario's ``placement_std``), its radius and peel thickness, its firmness; what
they do not share is each segment's knife placement and insertion, and the boundary's
irregularity, which turns with the wedge (docs/simulator.md). This runs ``robust`` on the
segments of an ``edgecut ablation --segments-per-fruit K`` run with a feedforward no
controller can have: at every tick, ``alpha`` times the change of the edge's pulp margin
from the nominal fruit's to this fruit's true **sphere** (its centre and inner radius, the
shared part of its boundary, the segment's irregularity left out), along ``robust``'s own
direction, the sum kept within the gain (and 9 mm over the path's last tenth, inside the
goal tolerance). With ``alpha = 1`` the nominal path is moved as if the fruit were the
nominal one; what a perfect memory of the fruit's geometry could add to ``robust`` is
about what this adds, if it adds anything.

It reads ground truth (the simulator's fruit): a yardstick, not a controller. Its own
check comes first: with ``alpha = 0`` it must give, segment by segment, the outcomes the
run stored for ``robust`` (``--check``, on by default: it stops if one differs).

Prints, per ``alpha``: the outcomes, the successes on segments 2..K and the clustered test
against the stored ``robust`` over fruits (Durkalski et al. 2003, with the fruit-bootstrap
interval of the difference). ``--json`` writes them.

Usage:
    python scripts/oracle_memory.py --config configs/calibrated/world-01.toml
        --run out/k4/world-01 --alpha 0.5,1 [--fruits 30] [--json oracle.json]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np


class SphereFeedforward:
    """``inner`` plus ``alpha`` times the fruit's true sphere's margin change (reads ``env``)."""

    def __init__(self, inner: Any, env: Any, alpha: float, gain: float = 0.01) -> None:
        self.inner, self.env, self.alpha, self.gain = inner, env, float(alpha), float(gain)

    def __getattr__(self, name: str) -> Any:  # entry offset, abort, events: the inner law's
        return getattr(self.inner, name)

    def reset(self) -> None:
        """The inner law's reset."""
        self.inner.reset()

    def shift(self, nominal: np.ndarray) -> float:
        """How far (m) toward the centre this fruit's sphere wants the nominal edge moved."""
        from edgecut.robot import Pose

        env = self.env
        fruit, nom = env.fruit, env.nominal_fruit
        pose = Pose.from_array(nominal)
        edge = pose.position + pose.matrix @ env.knife.edge_mid_in_tool
        margin = (fruit.radius - fruit.peel_thickness) - float(np.linalg.norm(edge - fruit.center))
        nominal_margin = (nom.radius - nom.peel_thickness) - float(
            np.linalg.norm(edge - nom.center)
        )
        return nominal_margin - margin

    def correct(
        self, time_index: int, phase: float, state: Any, nominal: np.ndarray
    ) -> tuple[np.ndarray, float]:
        """The inner law's correction plus the feedforward, within the gain."""
        offset, p = self.inner.correct(time_index, phase, state, nominal)
        if self.alpha == 0.0:
            return offset, p
        d = self.inner.tick_direction
        d = np.asarray(d) if d is not None else self.inner.direction(phase, state, nominal)
        total = offset + self.alpha * self.shift(nominal) * d
        limit = self.gain if phase < 0.9 else min(self.gain, 0.009)
        norm = float(np.linalg.norm(total))
        return (total * (limit / norm) if norm > limit else total), p


def run(
    config: Path, run_dir: Path, alphas: list[float], fruits: int | None, check: bool
) -> dict[str, Any]:
    """Every ``alpha`` on the run's segments; the check first (module docstring)."""
    from _yardstick import against_robust, read_run, versus_text

    from edgecut.campaign import TrialSpec
    from edgecut.config import load_scenario, with_segments_per_fruit
    from edgecut.control import controller_spec
    from edgecut.dmp import CartesianDMP
    from edgecut.protocol.ablation import controller_factory
    from edgecut.protocol.paper import stage_seed
    from edgecut.seeding import trial_session
    from edgecut.sim import CuttingEnv
    from edgecut.trial import run_trial

    table, k, n, stored = read_run(run_dir, fruits)
    sc = with_segments_per_fruit(load_scenario(config), k)

    classifier = json.loads((run_dir / "protocol" / "classifier.json").read_text())
    dmp_dict = TrialSpec.from_scenario(sc).dmp_dict
    env = CuttingEnv(sc)
    dmp = CartesianDMP.from_dict(dmp_dict)
    inner = controller_factory("robust", classifier, sc)()
    campaign = TrialSpec(sc, dmp_dict, None, seed=stage_seed(int(table["seed"]), "paired"))
    base = np.array([stored[(i // k, i % k)] == "success" for i in range(n * k)], dtype=float)
    clusters = np.arange(n * k) // k
    out: dict[str, Any] = {"config": str(config), "run": str(run_dir), "fruits": n, "rows": {}}
    for alpha in ([0.0] if check else []) + [a for a in alphas if not (check and a == 0.0)]:
        ctl = SphereFeedforward(inner, env, alpha)
        outcomes = []
        for i in range(n * k):
            seed, segment = trial_session(campaign.campaign_seed, k, i)
            rec = run_trial(
                env, dmp, ctl, seed=seed, mode=controller_spec("robust").mode,
                settle=campaign.settle, ik_iterations=campaign.ik_iterations,
                posture_gain=campaign.posture_gain, controller_name="oracle", segment=segment,
            )  # fmt: skip
            outcomes.append(rec.outcome)
            if alpha == 0.0 and check and rec.outcome != stored[(i // k, i % k)]:
                raise SystemExit(
                    f"the yardstick's check failed: with alpha 0, segment {i} gave "
                    f"{rec.outcome!r}, the run stored {stored[(i // k, i % k)]!r}"
                )
        row = against_robust(outcomes, base, clusters, k)
        out["rows"][f"{alpha:g}"] = row
        print(
            f"alpha {alpha:g}: {row['success']} / {n * k} ({row['outcomes']}); "
            f"segments 2-{k} {row['later_success']}; {versus_text(row['versus_robust'])}",
            flush=True,
        )
    if check:
        print(f"check: alpha 0 gave the run's stored robust outcome on all {n * k} segments")
    return out


def main(argv: list[str] | None = None) -> None:
    """Parse the arguments, run, print (and ``--json``)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", type=Path, required=True, help="The run's scenario file.")
    ap.add_argument("--run", type=Path, required=True, help="The ablation run's folder.")
    ap.add_argument("--alpha", default="0.5,1", help="Comma-separated feedforward fractions.")
    ap.add_argument("--fruits", type=int, default=None, help="Only the first N fruits.")
    ap.add_argument("--no-check", action="store_true", help="Skip the alpha = 0 check.")
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args(argv)
    from _yardstick import floats, require_run

    alphas = floats(args.alpha, "--alpha", 0.0, 2.0)
    require_run(args.run)
    result = run(args.config, args.run, alphas, args.fruits, not args.no_check)
    if args.json is not None:
        args.json.write_text(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
