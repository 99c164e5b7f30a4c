"""Train the medium classifier on open-loop trials, then cut the same fruits with two controllers.

The library's path from data to a closed loop, in a few lines: a campaign of open-loop
trials of the nominal DMP, a classifier trained on their 24-snapshot traces (labelled by
outcome, as in the paper), and two named controllers (the paper's and the improved
``robust``) run on the same fresh fruits. The figure shows one fruit: the offset each
controller applied (positive: away from the peel) and the belief it read.

Usage:
    python examples/closed_loop.py [figure.png] [--trials 24] [--fruits 4]
"""

from __future__ import annotations

import argparse
import functools
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from edgecut.campaign import TrialSpec, run_campaign  # noqa: E402
from edgecut.config import load_scenario  # noqa: E402
from edgecut.control import controller_spec, make_controller, scenario_radial  # noqa: E402
from edgecut.medium import MediumClassifier, SnapshotDataset  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("figure", nargs="?", default="closed_loop.png")
    ap.add_argument("--trials", type=int, default=24, help="Open-loop training trials.")
    ap.add_argument("--fruits", type=int, default=4, help="Fresh fruits per controller.")
    args = ap.parse_args()

    # 1. Open-loop trials, every path run to its end for its 24 snapshots.
    scenario = load_scenario(on_failure="continue")
    spec = TrialSpec.from_scenario(scenario, seed=1)
    dataset = run_campaign(spec, args.trials, progress=False)
    print(f"open loop: {sum(r.success for r in dataset)} / {len(dataset)} succeeded")

    # 2. The classifier on the outcome-labelled traces.
    classifier = MediumClassifier().fit_dataset(SnapshotDataset.from_records(dataset))
    print(f"classifier: median belief on successful trials {classifier.pulp_belief_:.2f}")

    # 3. Two controllers on the same fresh fruits (same campaign seed).
    closed = load_scenario()
    toward_center = (-scenario_radial(closed)).tolist()
    runs = {}
    for name in ("paper", "robust"):
        factory = functools.partial(
            make_controller, name, classifier.to_dict(), toward_center,
            control_dt=closed.physics.control_dt, center=list(closed.fruit.center),
        )  # fmt: skip
        cl_spec = TrialSpec(
            closed,
            spec.dmp_dict,
            factory,
            mode=controller_spec(name).mode,
            seed=2,
            controller_name=name,
        )
        runs[name] = run_campaign(cl_spec, args.fruits, progress=False)
        outcomes = ", ".join(r.outcome for r in runs[name])
        print(f"{name}: {sum(r.success for r in runs[name])} / {args.fruits} ({outcomes})")

    fig, (ax0, ax1) = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
    for name, recs in runs.items():
        rec = recs[0]
        away = np.asarray(toward_center) + np.array([0.0, 0.0, 1.0])  # either half's direction
        signed = np.linalg.norm(rec.offset, axis=1) * np.sign(rec.offset @ away)
        ax0.plot(rec.t, signed * 1e3, label=f"{name} ({rec.outcome})")
        ax1.plot(rec.t, rec.belief, label=name)
    ax0.set_ylabel("offset away from\nthe peel (mm)")
    ax1.set_ylabel("Pr(peel)")
    ax1.set_xlabel("time (s)")
    ax0.legend()
    ax0.set_title("The same fruit, two controllers")
    fig.tight_layout()
    fig.savefig(args.figure, dpi=120)
    print(f"saved {Path(args.figure)}")


if __name__ == "__main__":
    main()
