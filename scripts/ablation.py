"""Every named controller on the same fruits: the ablation table of the improved controller.

Trains the classifier by the paper's protocol (``edgecut reproduce`` with the paired and
improved stages off), then runs open loop and each controller of
:data:`edgecut.control.CONTROLLERS` on the same ``--trials`` fresh fruits (the same trial
seeds), and prints one row per controller: successes with a Wilson 95 % interval, failures
by mode, and McNemar's exact test against open loop and against the paper's controller.

With ``--residual`` it adds the row ``servo+residual``: the servo on a classifier trained
by the same protocol on the same trials with the residual feature map (efforts minus the
dataset's mean effort at each time index) instead of the paper's.

Usage:
    python scripts/ablation.py --out out/ablation --trials 300 [--config FILE]
        [--controllers paper,servo,...] [--residual] [--workers 2] [--seed 0] [--resume]

Writes ``ablation.json`` and ``ablation.md`` under ``--out``.
"""

from __future__ import annotations

import argparse
import functools
import json
from pathlib import Path

from edgecut.campaign import TrialSpec, run_campaign
from edgecut.config import load_scenario
from edgecut.control import CONTROLLERS, controller_spec, make_controller, scenario_radial
from edgecut.medium import paper_protocol
from edgecut.protocol import mcnemar_paired, outcome_summary, reproduce, stage_seed
from edgecut.trial import TrialRecord


def _row(name: str, s: dict, vs_open: dict | None, vs_paper: dict | None) -> str:
    lo, hi = s["ci95"]
    f = s["failures"]

    def test(m: dict | None) -> str:
        return "—" if m is None else f"{m['b']} / {m['c']}, p = {m['p']:.2g}"

    return (
        f"| {name} | {s['success']} / {s['trials']} ({100 * s['success_rate']:.0f} %, "
        f"{100 * lo:.0f}-{100 * hi:.0f} %) | {f['stuck_in_peel']} | {f['segment_torn']} | "
        f"{f['aborted']} | {test(vs_open)} | {test(vs_paper)} |"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("out/ablation"))
    ap.add_argument("--trials", type=int, default=300)
    ap.add_argument("--config", default=None)
    ap.add_argument("--controllers", default=",".join(CONTROLLERS))
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--seed", type=int, default=None)
    ap.add_argument("--residual", action="store_true", help="Add servo on residual features.")
    ap.add_argument("--resume", action="store_true", help="Keep the trials already under --out.")
    args = ap.parse_args()
    names = [n.strip() for n in args.controllers.split(",") if n.strip()]
    specs = [controller_spec(n) for n in names]  # refuse an unknown name before any work
    scenario = load_scenario(args.config)
    seed = scenario.seed if args.seed is None else args.seed
    base = reproduce(
        scenario,
        out=args.out / "protocol",
        seed=seed,
        workers=args.workers,
        improved="none",
        resume=args.resume,
        progress=False,
        log=print,
    )
    classifier = base.classifier.to_dict()
    dmp = TrialSpec.from_scenario(scenario).dmp_dict
    toward = (-scenario_radial(scenario)).tolist()
    p_seed = stage_seed(seed, "paired")
    runs: dict[str, list[TrialRecord]] = {}
    runs["open_loop"] = run_campaign(
        TrialSpec(scenario, dmp, None, seed=p_seed),
        args.trials,
        store=args.out / "store" / "open_loop",
        workers=args.workers,
        resume=args.resume,
        progress=False,
    )
    for spec in specs:
        factory = functools.partial(
            make_controller,
            spec.name,
            classifier,
            toward,
            control_dt=scenario.physics.control_dt,
            center=list(scenario.fruit.center),
        )
        runs[spec.name] = run_campaign(
            TrialSpec(
                scenario, dmp, factory, mode=spec.mode, seed=p_seed, controller_name=spec.name
            ),
            args.trials,
            store=args.out / "store" / spec.name,
            workers=args.workers,
            resume=args.resume,
            progress=False,
        )
        print(f"{spec.name}: {outcome_summary(runs[spec.name])['success']} / {args.trials}")
    if args.residual:
        sizes = base.results["sizes"]
        res = paper_protocol(
            base.dataset,
            n_test=sizes["n_test"],
            n_folds=sizes["n_folds"],
            seed=seed,
            feature_map="residual",
        )
        factory = functools.partial(
            make_controller,
            "servo",
            res.model.to_dict(),
            toward,
            control_dt=scenario.physics.control_dt,
            center=list(scenario.fruit.center),
        )
        runs["servo+residual"] = run_campaign(
            TrialSpec(
                scenario,
                dmp,
                factory,
                mode=controller_spec("servo").mode,
                seed=p_seed,
                controller_name="servo+residual",
            ),
            args.trials,
            store=args.out / "store" / "servo+residual",
            workers=args.workers,
            progress=False,
        )
        print(
            f"servo+residual: {outcome_summary(runs['servo+residual'])['success']} / {args.trials}"
        )
    table = {
        "scenario": scenario.name,
        "seed": seed,
        "trials": args.trials,
        "classifier_test_misclassification": base.results["classifier"]["test"][
            "misclassification"
        ],
        "rows": {},
    }
    lines = [
        f"Scenario `{scenario.name}`, seed {seed}, {args.trials} paired fruits.",
        "",
        "| controller | success (95 % CI) | stuck | torn | aborted | vs open loop b / c |"
        " vs paper b / c |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    for name, recs in runs.items():
        s = outcome_summary(recs)
        vs_open = None if name == "open_loop" else mcnemar_paired(runs["open_loop"], recs)
        vs_paper = (
            mcnemar_paired(runs["paper"], recs)
            if "paper" in runs and name not in ("paper", "open_loop")
            else None
        )
        table["rows"][name] = {**s, "vs_open_loop": vs_open, "vs_paper": vs_paper}
        lines.append(_row(name, s, vs_open, vs_paper))
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "ablation.json").write_text(json.dumps(table, indent=2) + "\n")
    (args.out / "ablation.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
