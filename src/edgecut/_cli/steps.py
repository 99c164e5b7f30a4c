"""The protocol one step at a time: demonstrate, fit, collect, train, evaluate, run.

``edgecut demo``, ``fit-dmp``, ``collect``, ``train``, ``evaluate`` and ``run``. The
library is imported when a command runs, so that ``edgecut --help`` stays fast.
"""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Any

import typer

from edgecut._cli import arm
from edgecut._cli import view as live
from edgecut._cli.commands import check_collect_store, check_feature_map, check_run
from edgecut._cli.errors import CliError, about
from edgecut._cli.options import (
    CONFIG,
    CONTROLLER_NAMES,
    SEED,
    SEGMENTS,
    WORKERS,
    config_scenario,
    store_dataset,
    trial_spec,
    with_segments,
)
from edgecut._cli.paths import input_file, output_file

__all__ = [
    "collect_command",
    "demo_command",
    "evaluate_command",
    "fit_dmp_command",
    "run_command",
    "train_command",
]


def demo_command(
    config: Path | None = CONFIG,
    out: Path = typer.Option(Path("demo.csv"), "--out", "-o", help="CSV to write."),
    seed: int = typer.Option(0, "--seed", min=0, help="Seed of the hand's tremor."),
) -> None:
    """Record the scripted kinesthetic demonstration as a CSV of t, x, y, z, qw, qx, qy, qz.

    Example:
        edgecut demo --out demo.csv
    """
    from edgecut.sim import CuttingEnv
    from edgecut.sim.demonstrator import CSV_COLUMNS

    output_file(out, "--out")
    env = CuttingEnv(config_scenario(config))
    d = env.demonstration(seed)
    with about(out, "--out"), out.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(CSV_COLUMNS)
        for t, pose in zip(d.t, d.poses, strict=True):
            w.writerow([repr(float(t)), *(repr(float(v)) for v in pose)])
    typer.echo(f"wrote {len(d.t)} poses to {out}")


def fit_dmp_command(
    demo_csv: Path = typer.Argument(..., help="Demonstration CSV (t, x, y, z, qw, qx, qy, qz)."),
    out: Path = typer.Option(Path("dmp.json"), "--out", "-o", help="DMP JSON to write."),
    config: Path | None = CONFIG,
) -> None:
    """Fit the nominal Cartesian DMP to a demonstration, with the scenario's DMP settings.

    Example:
        edgecut fit-dmp demo.csv --out dmp.json
    """
    from edgecut.dmp import CartesianDMP
    from edgecut.sim.demonstrator import load_demonstration_csv

    input_file(demo_csv, "DEMO_CSV")
    output_file(out, "--out")
    nominal = config_scenario(config).nominal
    with about(demo_csv, "DEMO_CSV"):
        d = load_demonstration_csv(demo_csv)
        dmp = CartesianDMP(**nominal.model_dump()).fit(d.t, d.poses)
    with about(out, "--out"):
        dmp.save(out)
    typer.echo(f"fitted a {nominal.n_basis}-basis DMP over {dmp.tau_:.2f} s; wrote {out}")


def collect_command(
    n: int = typer.Option(
        111, "--trials", "-n", min=1, help="Open-loop trials (fruits, with --segments-per-fruit)."
    ),
    out: Path = typer.Option(Path("store"), "--out", "-o", help="Trial store folder."),
    config: Path | None = CONFIG,
    dmp: Path | None = typer.Option(None, "--dmp", help="DMP JSON (default: fit the demo)."),
    seed: int | None = SEED,
    workers: int = WORKERS,
    resume: bool = typer.Option(False, "--resume", help="Run only the missing trials."),
    scheduler: str | None = typer.Option(None, "--scheduler", help="Dask scheduler address."),
    robot: Path | None = arm.ROBOT,
    view: bool = live.VIEW,
    view_to: str | None = live.VIEW_TO,
    segments: int | None = SEGMENTS,
) -> None:
    """Collect open-loop trials (each run to the end of its path) into a trial store.

    With --segments-per-fruit K, --trials N fruits are cut K segments each: N K trials.

    Example:
        edgecut collect --trials 111 --out store --workers 2
    """
    from edgecut._cli.commands import run_collect

    # N fruits of K segments (the flag's, else the scenario's): N K trials.
    n *= with_segments(config_scenario(config, seed), segments).fruit.segments_per_fruit
    check_collect_store(out, n, resume)
    live.check(view, view_to, robot)
    if dmp is not None:
        input_file(dmp, "--dmp")
    spec = trial_spec(config, dmp, seed, continue_after_failure=True, segments_per_fruit=segments)
    if robot is not None:
        return arm.collect(robot, spec, n, out, resume, dmp)
    with live.campaigns(view, view_to):
        typer.echo(run_collect(spec, n, out, workers, scheduler, resume))


def train_command(
    store: Path = typer.Argument(..., help="Trial store (from collect or import)."),
    out: Path = typer.Option(Path("classifier.json"), "--out", "-o", help="Model JSON."),
    feature_map: str = typer.Option("paper", "--feature-map", help="paper, residual or window."),
    c: float = typer.Option(1.0, "--C", help="Inverse L2 strength (C = 1 / lambda)."),
) -> None:
    """Train the medium classifier on every trial of a store; save it as JSON.

    Example:
        edgecut train store --out classifier.json
    """
    from edgecut.medium import MediumClassifier

    check_feature_map(feature_map)
    if not 0.0 < c < float("inf"):
        raise CliError(f"--C must be a finite number > 0 (C = 1 / lambda); got {c}")
    output_file(out, "--out")
    ds = store_dataset(store)
    with about(store, "STORE"):
        clf = MediumClassifier(feature_map=feature_map, C=c, n_joints=ds.n_joints).fit_dataset(ds)
    with about(out, "--out"):
        clf.save(out)
    typer.echo(f"trained on {ds.n_trials} trials; wrote {out}")


def evaluate_command(
    store: Path = typer.Argument(..., help="Trial store."),
    n_test: int | None = typer.Option(
        None, "--n-test", min=1, help="Held-out trials (default 21/111)."
    ),
    folds: int = typer.Option(10, "--folds", min=2, help="Cross-validation folds."),
    seed: int = typer.Option(0, "--seed", min=0, help="Seed of the split."),
    feature_map: str = typer.Option("paper", "--feature-map", help="paper, residual or window."),
) -> None:
    """The paper's Table I on a store: trial split, grouped CV, held-out test.

    Example:
        edgecut evaluate store --folds 10
    """
    from edgecut.medium import paper_protocol

    check_feature_map(feature_map)
    ds = store_dataset(store)
    with about(store, "STORE"):
        res = paper_protocol(ds, n_test=n_test, n_folds=folds, seed=seed, feature_map=feature_map)
    typer.echo(res.table_markdown())


def run_command(
    config: Path | None = CONFIG,
    seed: int = typer.Option(0, "--seed", min=0, help="Trial seed."),
    dmp: Path | None = typer.Option(None, "--dmp", help="DMP JSON (default: fit the demo)."),
    classifier: Path | None = typer.Option(
        None, "--classifier", help="Model JSON: run closed loop with --controller."
    ),
    controller: str | None = typer.Option(
        None,
        "--controller",
        help=f"Controller with --classifier (default paper): {CONTROLLER_NAMES}.",
    ),
    mode: str | None = typer.Option(
        None, "--mode", help="paper (24 segments) or continuous; default: the controller's."
    ),
    render: Path | None = typer.Option(
        None, "--render", help="Write a GIF (or a PNG still) of the trial."
    ),
    robot: Path | None = arm.ROBOT,
    view: bool = live.VIEW,
    view_to: str | None = live.VIEW_TO,
    session: Path | None = typer.Option(
        None,
        "--session",
        help="A fruit session's trial store: the trial is the next segment of its last "
        "fruit (--seed: the session's seed), stored there with a remembering controller's "
        "memory.",
    ),
    new_fruit: bool = typer.Option(
        False, "--new-fruit", help="With --session: the first segment of a new fruit."
    ),
) -> None:
    """Run one trial, open loop or closed loop, and print its outcome.

    With --session STORE the trial is one segment of a fruit session, the person at the arm
    saying what it is: the next segment of the store's last fruit, or, with --new-fruit, a
    new fruit's first.

    Example:
        edgecut run --seed 3 --classifier classifier.json --controller servo --render trial.gif
        edgecut run --session fruits --new-fruit --classifier c.json --controller memory
    """
    inputs = {"--config": config, "--dmp": dmp, "--classifier": classifier}
    check_run(controller, classifier, mode, render, inputs)
    if new_fruit and session is None:
        raise CliError("--new-fruit is for --session STORE: it starts a new fruit there")
    if session is not None and render is not None:
        raise CliError("--render and --session: render a session's trial from its store")
    viewer = live.trial(view, view_to, robot)  # the view opens now: a bad target, no work
    from edgecut.control import controller_spec, make_controller, scenario_radial
    from edgecut.dmp import CartesianDMP
    from edgecut.medium import MediumClassifier
    from edgecut.sim import CuttingEnv

    scenario = config_scenario(config)
    cspec = controller_spec(controller or "paper")
    build = None  # builds the controller for an arm (the robot's; None: the PR2)
    if classifier is not None:
        with about(classifier, "--classifier"):
            model = MediumClassifier.load(classifier).to_dict()

        def build(on: Any = None) -> Any:
            with about(classifier, "--classifier"):
                return make_controller(
                    cspec.name, model, (-scenario_radial(scenario)).tolist(),
                    control_dt=scenario.physics.control_dt,
                    center=list(scenario.fruit.center), arm=on,
                )  # fmt: skip

    nominal = CartesianDMP.from_dict(trial_spec(config, dmp, None).dmp_dict)
    if session is not None:
        from edgecut._cli.real_arm import session_command

        name = cspec.name if build is not None else "open_loop"
        session_command(
            robot, scenario, nominal, build, seed, mode or cspec.mode, session, new_fruit,
            controller_name=name, dmp_given=dmp is not None,
        )  # fmt: skip
        return
    if robot is not None:
        return arm.run(robot, scenario, nominal, build, seed, mode or cspec.mode, render, dmp)
    ctl = build() if build is not None else None
    env = CuttingEnv(scenario)
    rec = viewer.run_trial(env, nominal, ctl, seed=seed, mode=mode or cspec.mode)
    typer.echo(f"seed {seed}: {rec.outcome} at {rec.outcome_time:.2f} s: {rec.reason}")
    if render is not None:
        from edgecut.sim.render import render_still, render_trial

        assert env.fruit is not None
        with about(render, "--render"):
            if render.suffix.lower() == ".gif":
                render_trial(env.fruit, rec, render)
            else:
                render_still(env.fruit, rec.q[-1], render)
        typer.echo(f"wrote {render}")
