"""``edgecut learn``: a policy trained by augmented random search through ``edgecut/Scoop-v0``.

A thin wrapper over :mod:`edgecut.learn`: the worlds are read and every argument checked
before any work; the library (and Gymnasium) is imported when it runs.
"""

from __future__ import annotations

import shlex
from pathlib import Path

import typer

from edgecut._cli.errors import CliError, on_interrupt, quoted
from edgecut._cli.paths import output_dir

__all__ = ["learn_command"]


def _check(
    top: int | None, directions: int, step_size: float, noise: float, torn_reward: float
) -> None:
    if top is not None and top > directions:
        raise CliError(f"--top {top} exceeds --directions {directions}; expected 1..{directions}")
    for flag, value in (("--step-size", step_size), ("--noise", noise)):
        if not 0.0 < value <= 10.0:
            raise CliError(f"{flag} must be in (0, 10]; got {value!r}")
    if not -10.0 <= torn_reward <= 1.0:
        raise CliError(f"--torn-reward must be in [-10, 1]; got {torn_reward!r}")


def learn_command(
    out: Path = typer.Option(
        Path("out/learn"),
        "--out",
        "-o",
        help="Output folder: policy.json, log.json and worlds/ (each world's classifier, "
        "reused on a second run).",
    ),
    worlds: list[Path] = typer.Option(
        None,
        "--worlds",
        help="A scenario TOML file or a folder of world-NN.toml (repeat it for more; "
        "default: configs/calibrated).",
        show_default=False,
    ),
    iterations: int = typer.Option(20, "--iterations", min=1, help="ARS iterations."),
    directions: int = typer.Option(8, "--directions", min=1, help="Directions per iteration."),
    top: int | None = typer.Option(
        None, "--top", min=1, help="The best directions a step uses (default: all)."
    ),
    episodes: int = typer.Option(
        8, "--episodes", min=1, help="Fruits each candidate policy runs per iteration."
    ),
    step_size: float = typer.Option(0.02, "--step-size", help="ARS's step size α."),
    noise: float = typer.Option(0.05, "--noise", help="ARS's perturbation ν."),
    eval_episodes: int = typer.Option(
        64, "--eval-episodes", min=1, help="Held-out fruits of each evaluation."
    ),
    eval_every: int = typer.Option(5, "--eval-every", min=1, help="Evaluate every N iterations."),
    init: str = typer.Option(
        "paper", "--init", help="Start from 'paper' (the paper's law) or 'zero' (open loop)."
    ),
    torn_reward: float = typer.Option(
        0.0,
        "--torn-reward",
        help="Reward of a trial that tears the segment (a success is 1, any other failure 0).",
    ),
    seed: int = typer.Option(0, "--seed", min=0, help="Seed of the directions and fruits."),
    workers: int = typer.Option(2, "--workers", "-j", min=1, help="Local worker processes."),
    quick: bool = typer.Option(
        False, "--quick", help="Train each world's classifier at reproduce --quick's sizes."
    ),
) -> None:
    """Train a linear policy by augmented random search through edgecut/Scoop-v0.

    Trains each world's classifier by the paper's protocol (OUT/worlds/<name>), then runs
    ARS (Mania, Guy & Recht 2018) on the policy u = clip(b + w . z) of the normalised
    observation, along the boundary normal, one correction per segment; the reward is a
    trial's success (and --torn-reward for a torn segment). Writes OUT/policy.json (load
    it with --controller ars after copying it to src/edgecut/control/policies/ars.json)
    and OUT/log.json (the learning curve). The result is the same for any --workers.

    Example:
        edgecut learn --iterations 2 --directions 2 --episodes 2 --quick --out out/learn
    """
    if init not in ("paper", "zero"):
        raise CliError(f"--init must be 'paper' or 'zero'; got {init!r}")
    _check(top, directions, step_size, noise, torn_reward)
    output_dir(out, "--out")
    if (out / "policy.json").is_dir():
        raise CliError(f"--out {quoted(out)}: policy.json is a folder; expected a file or none")
    try:
        import gymnasium  # noqa: F401
    except ImportError as exc:
        raise CliError(
            f"edgecut learn needs Gymnasium: pip install 'edgecut[gym]' ({exc})"
        ) from None
    from edgecut.calibrate.ensemble import load_worlds
    from edgecut.config import config_dir

    paths = list(worlds or []) or [config_dir() / "calibrated"]
    loaded = load_worlds(paths, own_controller=False)
    from rich.console import Console

    from edgecut.learn import LearnSettings, prepare_worlds, train_policy
    from edgecut.protocol import PAPER_SIZES, QUICK_SIZES

    settings = LearnSettings(
        iterations=iterations,
        directions=directions,
        top=top,
        episodes=episodes,
        step_size=step_size,
        noise=noise,
        eval_episodes=eval_episodes,
        eval_every=eval_every,
        init=init,
        rewards={"segment_torn": torn_reward} if torn_reward else None,
    )
    console = Console(stderr=True)

    def say(msg: str) -> None:
        console.print(f"[bold]edgecut[/bold] {msg}", highlight=False)

    flags = [
        *(f"--worlds {shlex.quote(str(p))}" for p in paths),
        f"--iterations {iterations} --directions {directions}",
        *([f"--top {top}"] if top is not None else []),
        f"--episodes {episodes} --step-size {step_size:g} --noise {noise:g}",
        f"--eval-episodes {eval_episodes} --eval-every {eval_every} --init {init}",
        *([f"--torn-reward {torn_reward:g}"] if torn_reward else []),
        f"--seed {seed}",
        *(["--quick"] if quick else []),
    ]
    command = "edgecut learn " + " ".join(flags)
    with on_interrupt(
        f"the worlds' classifiers trained so far are in {quoted(out / 'worlds')}; rerun the "
        "same command to reuse them"
    ):
        ready = prepare_worlds(
            [(w.name, w.scenario) for w in loaded],
            out / "worlds",
            seed=seed,
            sizes=QUICK_SIZES if quick else PAPER_SIZES,
            workers=workers,
            log=say,
        )
        result = train_policy(
            ready,
            out,
            settings=settings,
            seed=seed,
            workers=workers,
            provenance={"command": command, "classifier_sizes": "quick" if quick else "paper"},
            log=say,
        )
    typer.echo(f"wrote {result.policy_path} and {result.log_path}")
