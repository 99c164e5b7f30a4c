"""The held-out check of a calibration's waves, before and after the variance correction.

Rebuilds every wave's emulators of a calibration folder from its stored simulations
(:func:`edgecut.calibrate.history.rebuild_waves`, as ``edgecut calibrate`` fits them;
nothing is simulated) and prints, per model, wave (from the second) and fitted statistic,
the fraction of the wave's simulations whose standardised error under the previous wave's
emulator is within 2, and their mean square: at the emulator's fitted variance (the method
before) and with the factor of its cross-validation (the emulator as the waves now use it),
with the factors. ``--posterior`` adds the posterior's model probabilities and the emulated
tail probabilities of the held-out counts, before and after (importance sampling on the
emulators, as the calibration samples it).

Usage:
    python scripts/holdout_check.py calibrations/sourced [--posterior] [--json FILE]
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Sequence
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np

from edgecut.calibrate.emulate import Emulator


def _load(folder: Path, pattern: str) -> list[dict[str, Any]]:
    return [json.loads(p.read_text()) for p in sorted(folder.glob(pattern))]


def main() -> None:
    """Print the table (and write ``--json``)."""
    from edgecut.calibrate.history import rebuild_waves, validator
    from edgecut.calibrate.noise import noise_model
    from edgecut.calibrate.priors import Priors
    from edgecut.calibrate.targets import STATISTICS, targets_from_dict

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("folder", type=Path)
    ap.add_argument("--posterior", action="store_true")
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args()
    plan = json.loads((args.folder / "calibration.json").read_text())
    s, fitted = plan["settings"], plan["fitted"]
    priors = Priors.model_validate(plan["priors"])
    out: dict[str, Any] = {"waves": {}, "posterior": {}}
    emulators: dict[str, list[Emulator]] = {}
    sims: dict[str, list[dict[str, Any]]] = {}
    for m in priors.model_names:
        sims[m] = _load(args.folder / "sims" / m, "*.json")
        if not sims[m]:
            continue
        ems, rows = rebuild_waves(sims[m], fitted, seed=s["seed"], restarts=s["restarts"])
        emulators[m] = ems
        out["waves"][m] = rows
        for w, row in enumerate(rows[1:], start=2):
            print(f"{m}, wave {w}: within 2 (mean z²), fitted -> corrected; factor")
            for n in fitted:
                if n not in row["held_out_check_fitted"] or n not in row["held_out_check"]:
                    print(f"  {n:38s} no held-out check (no emulator, or no finite value)")
                    continue
                b, a = row["held_out_check_fitted"][n], row["held_out_check"][n]
                print(
                    f"  {n:38s} {b['within_2']:.2f} ({b['mean_z2']:.2f}) -> "
                    f"{a['within_2']:.2f} ({a['mean_z2']:.2f}); "
                    f"cv {rows[w - 2]['cv_inflation'][n]:.2f}, held out {row['inflation'][n]:.2f}"
                )
    if args.posterior:
        from edgecut.calibrate.posterior import importance_posterior
        from edgecut.calibrate.tail import held_out_emulators, tail_probabilities
        from edgecut.config import scenario_from_dict

        targets = targets_from_dict(plan["targets"])
        scenario = scenario_from_dict(plan["scenario"])
        reps = _load(args.folder / "noise", "*.json")
        settings = SimpleNamespace(**s)
        noise = {
            m: noise_model(
                [r for r in reps if r["meta"]["model"] == m],
                fitted,
                targets,
                plan["sizes"],
                settings,
                pool=reps,
            )
            for m in emulators
        }
        observed = targets.observed()
        z = np.array([observed[n] for n in fitted])
        valid = {m: validator(priors, scenario, m) for m in emulators}
        counts = [n for n in observed if STATISTICS[n].stage == "closed_loop"]
        for tag, inflate in (("before", False), ("after", True)):
            waves: dict[str, Sequence[Emulator]] = {
                m: e if inflate else [x.inflated(np.ones(len(fitted))) for x in e]
                for m, e in emulators.items()
            }
            post = importance_posterior(
                priors,
                z,
                waves,
                noise,
                valid,
                draws=s["draws"],
                keep=s["population"] * 10,
                seed=s["seed"],
            )
            held = held_out_emulators(sims, counts, s["seed"], s["restarts"], inflate=inflate)
            tails = tail_probabilities(
                held,
                priors,
                valid,
                post,
                observed,
                n_obs=int(targets.sizes.closed_loop),
                n_sim=int(plan["sizes"]["closed_loop"]),
                draws=s["tail_draws"],
                seed=s["seed"],
            )
            out["posterior"][tag] = {
                "model_probability": post.model_probability,
                "ess": post.ess,
                "tail_probability": tails,
            }
            print(f"{tag}: model probabilities {post.model_probability}, ESS {post.ess}")
            for n, t in tails.items():
                print(f"  {n}: P(at least {t['observed_count']} of {t['trials']}) = ", end="")
                print(f"{t['prior']:.3g} over the prior, {t['posterior']:.3g} over the posterior")
    if args.json is not None:
        from edgecut.calibrate.runner import write_json

        write_json(args.json, out)


if __name__ == "__main__":
    main()
