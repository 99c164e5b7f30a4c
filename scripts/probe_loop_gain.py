"""How strongly does the paper's one-correction-per-segment loop feed back on itself?

The paper's law sets the offset of segment k + 1 from the belief read at the end of segment
k. If that belief follows the offset's own change (the arm moving sideways loads its joints,
the blade presses on the tissue), the sampled loop oscillates with period two once
``2 g dp/ds`` exceeds one. This script forces that oscillation: it alternates the offset
along the paper's schedule by +/- ``--amplitude`` between segments (a trained classifier
reads the efforts but does not act), and prints the mean belief read after moving toward
the pulp and after moving toward the peel, and the loop gain ``2 g Δp / (2 A)`` it implies.
With ``--air`` the tissue force is switched off (the arm alone), which separates the arm's
own tracking efforts from the fruit's response.

Usage:
    python scripts/probe_loop_gain.py CLASSIFIER.json [--trials 6] [--amplitude 0.002]
        [--gain 0.01] [--air] [--config FILE]

With ``edgecut reproduce --out out``, the classifier is ``out/classifier.json``.
"""

from __future__ import annotations

import argparse
from typing import Any

import numpy as np
from _probe import ImposedOffset, probe_setup

from edgecut.trial import run_trial


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("classifier")
    ap.add_argument("--trials", type=int, default=6)
    ap.add_argument("--amplitude", type=float, default=0.002)
    ap.add_argument("--gain", type=float, default=0.01, help="The law's gain g (m).")
    ap.add_argument("--air", action="store_true", help="Switch the tissue force off.")
    ap.add_argument("--config", default=None)
    args = ap.parse_args()
    clf, env, dmp, toward = probe_setup(args.classifier, args.config)
    if args.air:
        from edgecut.sim.fruit import PULP
        from edgecut.sim.tissue import TissueSample

        def no_force(edge_mid: np.ndarray, *_: Any) -> TissueSample:
            return TissueSample(np.zeros(3), edge_mid, PULP, 0.0, 0.001, 0.0, 0.0)

        real_reset = env.reset

        def reset(**kw: Any) -> Any:
            state = real_reset(**kw)
            env.tissue.step = no_force  # type: ignore[method-assign]
            return state

        env.reset = reset  # type: ignore[method-assign]
    to_pulp: list[float] = []
    to_peel: list[float] = []
    for s in range(args.trials):
        amp = args.amplitude
        ctl = ImposedOffset(clf, toward, lambda k, a=amp: a if k % 2 == 0 else -a)
        run_trial(env, dmp, ctl, seed=777 + s)
        # belief k is read at the end of segment k, after the arm moved to offset k - 1's
        # sign: +A (toward the pulp) when k - 1 is even.
        for k, p in enumerate(ctl.beliefs[1:], start=1):
            (to_pulp if (k - 1) % 2 == 0 else to_peel).append(p)
    p_pulp, p_peel = float(np.mean(to_pulp)), float(np.mean(to_peel))
    slope = (p_peel - p_pulp) / (2 * args.amplitude)
    print(
        f"{'air' if args.air else 'fruit'}, +/-{args.amplitude * 1e3:.1f} mm, {args.trials} "
        f"trials: belief after moving toward the pulp {p_pulp:.2f}, toward the peel "
        f"{p_peel:.2f}; loop gain 2 g dp/ds = {2 * args.gain * slope:.2f} "
        "(the paper's sampled law oscillates above 1)"
    )


if __name__ == "__main__":
    main()
