"""A second yardstick for memory: does a fruit's earlier segments tell which set point suits it?

The fruit's segments share its peel's response to the blade as well as its geometry (its
firmness scales both media: docs/simulator.md), and ``robust`` regulates the classifier's
belief to a set point. If a fruit's peel made the belief read high or low on every segment,
the set point that worked on its first segments would work on its later ones, and a memory
could pick it. This measures that on the segments of an ``edgecut ablation
--segments-per-fruit K`` run: ``robust`` at other set points (``--setpoints``) on the same
segments (``OUT/store/robust-spX``, resumable), and then, with the run's stored ``robust``
(at its own set point) among them:

* **chosen on the fruit's earlier segments**: for each later segment ``k``, the set point
  with the most successes on the fruit's segments before ``k`` (ties to ``robust``'s own),
  scored on segment ``k``: what a memory that could try every set point on the earlier
  segments would get; no controller can (it tries one a segment), so it is generous;
* **chosen on the first segment**: the same with segment 1 alone;
* **the best per fruit, after the fact**: each fruit's best set point on its segments
  2..K themselves, chosen on the outcomes it is scored on (selection on noise: an upper
  bound no memory reaches, not an estimate).

Against ``robust`` on segments 2..K. Prints them; ``--json`` writes them.

Usage:
    python scripts/setpoint_memory.py --config configs/calibrated/world-01.toml
        --run out/k4/world-01 --out out/sp/world-01 [--setpoints 0.55,0.6,0.72,0.78]
        [--workers 2]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path
from typing import Any

import numpy as np


def choose(ok: np.ndarray) -> dict[str, int]:
    """The three scores of the module docstring from ``ok`` (S, fruits, K) of 0 / 1.

    Row 0 is ``robust`` at its own set point (the tie-break).
    """
    s, n, k = ok.shape
    earlier = first = 0
    for f in range(n):
        for j in range(1, k):
            score = ok[:, f, :j].sum(axis=1)
            c = 0 if score[0] == score.max() else int(np.argmax(score))
            earlier += int(ok[c, f, j])
        score = ok[:, f, 0]
        c = 0 if score[0] == score.max() else int(np.argmax(score))
        first += int(ok[c, f, 1:].sum())
    return {
        "robust": int(ok[0, :, 1:].sum()),
        "chosen_on_earlier_segments": earlier,
        "chosen_on_first_segment": first,
        "best_per_fruit_after_the_fact": int(ok[:, :, 1:].sum(axis=2).max(axis=0).sum()),
        "segments": int(n * (k - 1)),
    }


def _grid(records: Any, fruits: int, k: int) -> np.ndarray:
    ok = np.full((fruits, k), np.nan)
    for r in records:
        ok[r.fruit_index, r.segment_index] = r.outcome == "success"
    if np.isnan(ok).any():
        raise SystemExit(f"a store misses {int(np.isnan(ok).sum())} of {fruits * k} segments")
    return ok


def main(argv: list[str] | None = None) -> None:
    """Run the set points, score them, print (and ``--json``)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", type=Path, required=True, help="The run's scenario file.")
    ap.add_argument("--run", type=Path, required=True, help="The ablation run's folder.")
    ap.add_argument("--out", type=Path, required=True, help="Where the set points' trials go.")
    ap.add_argument("--setpoints", default="0.55,0.6,0.72,0.78")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args(argv)
    from _yardstick import floats, require_run

    setpoints = floats(args.setpoints, "--setpoints", 0.01, 0.99)
    require_run(args.run)

    from edgecut.campaign import TrialSpec, run_campaign
    from edgecut.config import load_scenario, with_segments_per_fruit
    from edgecut.control import controller_spec
    from edgecut.protocol.ablation import controller_factory
    from edgecut.protocol.paper import stage_seed
    from edgecut.store.trials import TrialStore

    table = json.loads((args.run / "ablation.json").read_text())
    fruits, k = int(table["trials"]), int(table["segments_per_fruit"])
    if k < 2:
        raise SystemExit(f"{args.run}: one segment a fruit; expected a fruit session")
    sc = with_segments_per_fruit(load_scenario(args.config), k)
    classifier = json.loads((args.run / "protocol" / "classifier.json").read_text())
    dmp = TrialSpec.from_scenario(sc).dmp_dict
    robust = controller_spec("robust")
    grids = [_grid(TrialStore(args.run / "store" / "robust").records(), fruits, k)]
    names = [f"robust (set point {robust.setpoint})"]
    for v in setpoints:
        spec = dataclasses.replace(robust, name=f"robust-sp{v:g}", setpoint=v)
        factory = controller_factory(spec, classifier, sc)
        trial = TrialSpec(
            sc, dmp, factory, mode=robust.mode, seed=stage_seed(int(table["seed"]), "paired"),
            controller_name=spec.name,
        )  # fmt: skip
        records = run_campaign(
            trial, fruits * k, store=args.out / "store" / spec.name, workers=args.workers,
            resume=True, progress=False,
        )  # fmt: skip
        grids.append(_grid(records, fruits, k))
        names.append(spec.name)
        print(f"{spec.name}: {int(grids[-1].sum())} / {fruits * k}", flush=True)
    scores = choose(np.stack(grids))
    print(f"segments 2-{k} ({scores['segments']}):")
    for key in (
        "robust", "chosen_on_earlier_segments", "chosen_on_first_segment",
        "best_per_fruit_after_the_fact",
    ):  # fmt: skip
        print(f"  {key.replace('_', ' ')}: {scores[key]}")
    if args.json is not None:
        args.json.write_text(json.dumps({"setpoints": names, **scores}, indent=1))


if __name__ == "__main__":
    main()
