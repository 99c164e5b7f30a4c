"""The deliberate probe's own check: what a touch of the flat reads against the true distance.

``robust`` with touches (:class:`edgecut.control.probe.FlatProbe`, ``floor = False``: it
touches and reads, and uses nothing) at ``--decisions`` on the segments of an ``edgecut
ablation --segments-per-fruit K`` run; at each touch the edge's true signed distance to the
boundary before the push (the tissue law's sample nearest the peel, read from the
simulator: this script is a yardstick) beside the force's rise the arm's efforts show. It
fits the touch's model ``ΔF = F_0 + k (D + δ)`` on the touches whose true ``D`` lies
inside the window ``[-δ, 0]``, and prints ``k``, ``F_0``, the correlation, and the error of
:func:`~edgecut.control.probe.wall_distance` with the fitted constants and with the
defaults of :class:`~edgecut.control.probe.ProbeGains` (which came from this script on
world-01). It also prints the outcomes, to show what the touches alone cost ``robust``.

Usage:
    python scripts/flat_probe.py --config configs/calibrated/world-01.toml
        --run out/k4/world-01 [--fruits 30] [--decisions 4,8,12,16,20] [--depth 0.004]
        [--json probe.json]
"""

from __future__ import annotations

import argparse
import json
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np


class TruthAtTouch:
    """``probe`` (a FlatProbe), recording the edge's true distance at each touch."""

    def __init__(self, probe: Any, env: Any) -> None:
        self.probe, self.env, self.truth = probe, env, {}

    def __getattr__(self, name: str) -> Any:
        return getattr(self.probe, name)

    def reset(self) -> None:
        """The probe's reset."""
        self.probe.reset()
        self.truth = {}

    def correct(self, time_index: int, phase: float, state: Any, nominal: Any) -> Any:
        """The probe's correction; the truth noted at a touch."""
        if time_index in self.probe.gains.decisions:
            self.truth[time_index] = float(self.env.tissue.edge_depth)
        return self.probe.correct(time_index, phase, state, nominal)


def fit(pairs: np.ndarray, depth: float) -> dict[str, Any]:
    """``k``, ``F_0`` and the estimate's errors from ``(true D, ΔF)`` rows."""
    from edgecut.control.probe import ProbeGains, wall_distance

    d, rise = pairs[:, 0], pairs[:, 1]
    inside = (d > -depth) & (d < 0.0)
    if inside.sum() < 3:
        raise SystemExit(f"only {int(inside.sum())} touches inside the window; need 3")
    k, c = np.polyfit(d[inside] + depth, rise[inside], 1)
    out: dict[str, Any] = {
        "touches": len(d), "inside": int(inside.sum()), "stiffness": float(k),
        "free_force": float(c), "correlation": float(np.corrcoef(d, rise)[0, 1]),
    }  # fmt: skip
    truth = np.clip(d, -depth, 0.0)
    for label, g in (
        ("fitted", ProbeGains(depth=depth, stiffness=max(k, 1e-6), free_force=max(c, 0.0))),
        ("default", ProbeGains(depth=depth)),
    ):
        err = np.array([wall_distance(r, g) for r in rise]) - truth
        out[label] = {"error_sd": float(err.std()), "error_median_abs": float(np.median(abs(err)))}
    return out


def run(config: Path, run_dir: Path, fruits: int | None, decisions: list[int], depth: float):
    """The touches on the run's segments; the fit (module docstring)."""
    import dataclasses

    from edgecut.campaign import TrialSpec
    from edgecut.config import load_scenario, with_segments_per_fruit
    from edgecut.control import controller_spec
    from edgecut.control.probe import ProbeGains
    from edgecut.dmp import CartesianDMP
    from edgecut.protocol.ablation import controller_factory
    from edgecut.protocol.paper import stage_seed
    from edgecut.seeding import trial_session
    from edgecut.sim import CuttingEnv
    from edgecut.trial import run_trial

    table = json.loads((run_dir / "ablation.json").read_text())
    k = int(table["segments_per_fruit"])
    n = int(table["trials"]) if fruits is None else min(int(fruits), int(table["trials"]))
    sc = with_segments_per_fruit(load_scenario(config), k)
    classifier = json.loads((run_dir / "protocol" / "classifier.json").read_text())
    dmp_dict = TrialSpec.from_scenario(sc).dmp_dict
    env = CuttingEnv(sc)
    dmp = CartesianDMP.from_dict(dmp_dict)
    gains = ProbeGains(decisions=tuple(decisions), depth=depth, floor=False)
    spec = dataclasses.replace(controller_spec("probe"), probe=gains)
    ctl = TruthAtTouch(controller_factory(spec, classifier, sc)(), env)
    campaign = TrialSpec(sc, dmp_dict, None, seed=stage_seed(int(table["seed"]), "paired"))
    pairs, outcomes = [], []
    for i in range(n * k):
        seed, segment = trial_session(campaign.campaign_seed, k, i)
        rec = run_trial(
            env, dmp, ctl, seed=seed, mode=spec.mode, settle=campaign.settle,
            ik_iterations=campaign.ik_iterations, posture_gain=campaign.posture_gain,
            controller_name="flat_probe", segment=segment,
        )  # fmt: skip
        outcomes.append(rec.outcome)
        for touch in ctl.probe.touches:
            j = touch["decision"]
            if j in ctl.truth and np.isfinite(touch["force_rise"]):
                pairs.append((ctl.truth[j], touch["force_rise"]))
    result = fit(np.array(pairs).reshape(-1, 2), depth)
    result["outcomes"] = dict(Counter(outcomes))
    result["segments"] = n * k
    return result


def main(argv: list[str] | None = None) -> None:
    """Parse the arguments, run, print (and ``--json``)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", type=Path, required=True, help="The run's scenario file.")
    ap.add_argument("--run", type=Path, required=True, help="The ablation run's folder.")
    ap.add_argument("--fruits", type=int, default=None, help="Only the first N fruits.")
    ap.add_argument("--decisions", default="4,8,12,16,20", help="Comma-separated, 1..22.")
    ap.add_argument("--depth", type=float, default=0.004, help="The push (m).")
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args(argv)
    from _yardstick import floats, require_run

    decisions = [int(v) for v in floats(args.decisions, "--decisions", 0, 22)]
    if not 0.0 < args.depth <= 0.01:
        raise SystemExit(f"--depth: expected a push in (0, 0.01] m; got {args.depth}")
    require_run(args.run)
    r = run(args.config, args.run, args.fruits, decisions, args.depth)
    print(
        f"{r['touches']} touches on {r['segments']} segments ({r['inside']} inside the window); "
        f"ΔF = {r['free_force']:.2f} N + {r['stiffness']:.0f} N/m × (D + {args.depth * 1e3:g} mm), "
        f"correlation {r['correlation']:.2f}"
    )
    for label in ("fitted", "default"):
        e = r[label]
        print(
            f"the estimate with the {label} constants: error {e['error_sd'] * 1e3:.2f} mm sd, "
            f"{e['error_median_abs'] * 1e3:.2f} mm median absolute"
        )
    print(f"outcomes with the touches and no floor: {r['outcomes']}")
    if args.json is not None:
        args.json.write_text(json.dumps(r, indent=1))


if __name__ == "__main__":
    main()
