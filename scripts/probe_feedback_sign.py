"""Does pushing the blade toward the peel raise Pr(peel)? The paper's law needs it to.

The correction ``Δ = 2 g (Pr(peel) - 0.5) d`` is a stable feedback only if moving the blade
against ``d`` (toward the peel) makes the classifier's belief rise. This script holds a
constant offset along the paper's schedule for whole trials, with a trained classifier
reading the efforts (but not acting on them), and prints the mean belief over the first
half of the path and the deepest peel penetration, for offsets from toward the centre to
away from it.

Usage:
    python scripts/probe_feedback_sign.py CLASSIFIER.json [--trials 8] [--config FILE]

With ``edgecut reproduce --out out``, the classifier is ``out/classifier.json``.
"""

from __future__ import annotations

import argparse

import numpy as np
from _probe import ImposedOffset, probe_setup

from edgecut.trial import run_trial


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("classifier")
    ap.add_argument("--trials", type=int, default=8)
    ap.add_argument("--config", default=None)
    args = ap.parse_args()
    clf, env, dmp, toward = probe_setup(args.classifier, args.config)
    print("offset along the schedule (+: toward the pulp), over", args.trials, "fruits")
    for offset in (0.004, 0.0, -0.003, -0.006, -0.010):
        beliefs, depths = [], []
        for s in range(args.trials):
            ctl = ImposedOffset(clf, toward, lambda _k, o=offset: o)
            rec = run_trial(env, dmp, ctl, seed=777 + s)
            beliefs.append(float(np.mean(ctl.beliefs[:12])))
            depths.append(float(rec.truth["peel_depth"][: rec.n_ticks // 2].max()))
        print(
            f"{offset * 1e3:+5.0f} mm: mean Pr(peel) over the first half {np.mean(beliefs):.2f}, "
            f"deepest peel penetration {np.mean(depths) * 1e3:.1f} mm"
        )


if __name__ == "__main__":
    main()
