"""Training a :class:`~edgecut.control.LinearPolicy` through ``edgecut/Scoop-v0`` by ARS.

:func:`train_policy` is what ``edgecut learn`` runs:

1. for each world (a scenario: a posterior draw of ``configs/calibrated/``), the paper's
   protocol trains its classifier (:func:`~edgecut.protocol.reproduce`, its closed-loop
   stage cut to one trial; into ``OUT/worlds/<name>``, reused on a second run);
2. a pilot pass runs the initial policy on iteration 0's fruits, whose states start the
   observation's statistics;
3. each iteration of :class:`~edgecut.learn.ars.AugmentedRandomSearch` runs the policies
   ``θ ± ν δ_k`` on ``episodes`` fruits each, through
   ``gymnasium.make("edgecut/Scoop-v0", ...)`` (paper mode, ``"schedule"`` actions along
   the boundary normal), one episode a trial; the reward is the env's ``rewards`` at the
   trial's end (1 for a success, 0 otherwise, unless ``rewards`` shapes it);
4. every ``eval_every`` iterations (and after the last) the policy runs on a fixed
   held-out set of ``eval_episodes`` fruits;
5. ``OUT/policy.json`` (the policy with its provenance) and ``OUT/log.json`` (the learning
   curve: per iteration the mean reward and success on the training fruits, and on the
   held-out ones where evaluated; episodes and seconds so far) are written.

Determinism: a training fruit's trial seed is drawn from ``SeedSequence([seed, 1,
iteration, direction, episode])`` (both signs of a direction run the same fruits), a
held-out fruit's from ``SeedSequence([seed, 2, k])``; episode ``e`` runs on world
``e mod n_worlds``. The rollouts are handed to ``workers`` loky processes in that fixed
order and their results read back in it, so the policy and the log are the same, to the
bit, for any number of workers.

After each iteration the statistics take in its states, and ``θ`` is re-expressed in the new
normalisation so that the policy's function is unchanged by that update (ARS V2 lets it
change; here the first update would otherwise turn the initial law into another one).
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import math
import platform
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from edgecut._version import __version__
from edgecut.config import Scenario
from edgecut.control.observation import OBSERVATION_NAMES
from edgecut.control.policy import LIMIT, LinearPolicy
from edgecut.exceptions import InvalidValueError
from edgecut.learn.ars import AugmentedRandomSearch, RunningStats
from edgecut.protocol import PAPER_SIZES, ProtocolSizes, reproduce

__all__ = [
    "LearnSettings",
    "LearnWorld",
    "TrainResult",
    "prepare_worlds",
    "renormalised",
    "train_policy",
]

N_OBS = len(OBSERVATION_NAMES)


@dataclass(frozen=True)
class LearnSettings:
    """The training's sizes and ARS's constants.

    Attributes:
        iterations: ARS iterations.
        directions: ``N``, directions per iteration.
        top: ``b``, the best directions a step uses (``None``: all ``N``).
        episodes: Fruits each candidate policy runs per iteration.
        step_size: ``α`` (in the normalised observation's units).
        noise: ``ν``.
        eval_episodes: Held-out fruits of each evaluation.
        eval_every: Evaluate every this many iterations (and after the last).
        init: ``"paper"``: start from the paper's law along the boundary normal (weight 2
            on ``belief``, bias -1); ``"zero"``: from ``u = 0`` (ARS's start, open loop).
        gain: The gain ``g`` (m).
        rewards: The env's reward per outcome (``None``: 1 for a success, 0 otherwise).
    """

    iterations: int = 20
    directions: int = 8
    top: int | None = None
    episodes: int = 8
    step_size: float = 0.02
    noise: float = 0.05
    eval_episodes: int = 64
    eval_every: int = 5
    init: str = "paper"
    gain: float = 0.01
    rewards: Mapping[str, float] | None = None

    def __post_init__(self) -> None:
        for name in ("iterations", "directions", "episodes", "eval_episodes", "eval_every"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise InvalidValueError(f"{name} must be an int >= 1; got {value!r}")
        if self.init not in ("paper", "zero"):
            raise InvalidValueError(f"init must be 'paper' or 'zero'; got {self.init!r}")


@dataclass(frozen=True)
class LearnWorld:
    """A world the policy trains in: its scenario and the classifier its protocol trained.

    Attributes:
        name: The world's name (its file's stem).
        scenario: The scenario.
        classifier: :meth:`~edgecut.medium.MediumClassifier.to_dict` of its classifier.
        token: A digest of both (a worker's environments are cached by it).
    """

    name: str
    scenario: Scenario
    classifier: dict[str, Any]
    token: str


@dataclass
class TrainResult:
    """What :func:`train_policy` made: the policy, its learning curve, the files."""

    policy: LinearPolicy
    log: dict[str, Any]
    policy_path: Path
    log_path: Path


def prepare_worlds(
    worlds: Sequence[tuple[str, Scenario]],
    out: Path,
    *,
    seed: int,
    sizes: ProtocolSizes = PAPER_SIZES,
    workers: int = 1,
    log: Callable[[str], None] | None = None,
) -> list[LearnWorld]:
    """Each world's classifier, trained by the paper's protocol into ``out/<name>``.

    The protocol's closed-loop stage is cut to one trial (the classifier does not depend on
    it); a second run with the same arguments reuses the trials already there.
    """
    say = log or (lambda _msg: None)
    made = []
    for name, scenario in worlds:
        t0 = time.perf_counter()
        run = reproduce(
            scenario,
            out=out / name,
            seed=seed,
            workers=workers,
            sizes=dataclasses.replace(sizes, closed_loop=1),
            improved="none",
            resume=True,
            progress=False,
        )
        clf = run.classifier.to_dict()
        digest = hashlib.sha256(
            json.dumps([scenario.model_dump(mode="json"), clf], sort_keys=True).encode()
        ).hexdigest()[:16]
        made.append(LearnWorld(name, scenario, clf, digest))
        say(f"world {name}: classifier trained ({time.perf_counter() - t0:.1f} s)")
    return made


# ------------------------------------------------------------------------- the rollouts
_ENVS: dict[tuple[str, str, float], Any] = {}


def _env(world: LearnWorld, gain: float, rewards: Mapping[str, float] | None) -> Any:
    """The worker's environment of ``world`` (built once per process)."""
    key = (world.token, json.dumps(dict(rewards or {}), sort_keys=True), gain)
    env = _ENVS.get(key)
    if env is None:
        import gymnasium

        import edgecut.gym  # noqa: F401  (registers edgecut/Scoop-v0)

        env = gymnasium.make(
            "edgecut/Scoop-v0",
            scenario=world.scenario,
            mode="paper",
            action="schedule",
            direction="radial",
            gain=gain,
            classifier=world.classifier,
            rewards=dict(rewards) if rewards else None,
        )
        _ENVS[key] = env
    return env


def _rollouts(
    worlds: Sequence[LearnWorld],
    policy: LinearPolicy,
    runs: Sequence[tuple[int, int]],
    rewards: Mapping[str, float] | None,
) -> list[tuple[float, str, np.ndarray]]:
    """Run ``policy`` on each ``(world index, trial seed)``: reward, outcome, states (n, 17)."""
    out = []
    for world_index, trial_seed in runs:
        env = _env(worlds[world_index], policy.gain, rewards)
        obs, _ = env.reset(seed=int(trial_seed))
        states, total, done = [obs], 0.0, False
        info: dict[str, Any] = {}
        while not done:
            u = policy(obs)
            obs, reward, terminated, truncated, info = env.step(
                np.array([0.0 if not math.isfinite(u) else u])
            )
            states.append(obs)
            total += float(reward)
            done = terminated or truncated
        out.append((total, str(info.get("outcome", "")), np.array(states)))
    return out


def _trial_seed(*key: int) -> int:
    state = np.random.SeedSequence(list(key)).generate_state(1, np.uint64)[0]
    return int(state >> np.uint64(1))


class _Runner:
    """Hands batches of rollouts to the workers in a fixed order and reads them back in it."""

    def __init__(self, worlds: Sequence[LearnWorld], workers: int, rewards: Any) -> None:
        self.worlds = list(worlds)
        self.workers = workers
        self.rewards = rewards
        self.episodes = 0

    def __call__(
        self, jobs: Sequence[tuple[LinearPolicy, list[tuple[int, int]]]]
    ) -> list[list[tuple[float, str, np.ndarray]]]:
        self.episodes += sum(len(runs) for _, runs in jobs)
        if self.workers == 1:
            return [_rollouts(self.worlds, p, runs, self.rewards) for p, runs in jobs]
        from joblib import Parallel, delayed

        task = functools.partial(_rollouts, self.worlds)
        return list(
            Parallel(n_jobs=self.workers, backend="loky", batch_size=1)(
                delayed(task)(p, runs, self.rewards) for p, runs in jobs
            )
        )


# ------------------------------------------------------------------------- the training
def _initial_policy(settings: LearnSettings) -> LinearPolicy:
    if settings.init == "paper":
        return LinearPolicy.paper("radial", settings.gain)
    return LinearPolicy(np.zeros(N_OBS), 0.0, direction="radial", gain=settings.gain)


def renormalised(policy: LinearPolicy, mean: np.ndarray, std: np.ndarray) -> np.ndarray:
    """``θ`` in the normalisation ``(mean, std)`` giving the same ``b + w · z`` (unclipped)."""
    w = policy.weights * (std / policy.std)
    b = policy.bias + float(policy.weights @ ((mean - policy.mean) / policy.std))
    return np.clip(np.append(w, b), -LIMIT / 10, LIMIT / 10)


def _summary(results: Sequence[tuple[float, str, np.ndarray]]) -> dict[str, float]:
    rewards = [r for r, _, _ in results]
    return {
        "reward": float(np.mean(rewards)),
        "success": float(np.mean([o == "success" for _, o, _ in results])),
        "torn": float(np.mean([o == "segment_torn" for _, o, _ in results])),
        "n": len(results),
    }


def train_policy(
    worlds: Sequence[LearnWorld],
    out: str | Path,
    *,
    settings: LearnSettings = LearnSettings(),
    seed: int = 0,
    workers: int = 1,
    provenance: Mapping[str, Any] | None = None,
    log: Callable[[str], None] | None = None,
) -> TrainResult:
    """Train a policy by ARS on ``worlds`` (the module docstring); write it and its log.

    Args:
        worlds: The worlds with their classifiers (:func:`prepare_worlds`).
        out: Output folder: ``policy.json`` and ``log.json``.
        settings: Sizes and constants.
        seed: The seed of the directions and the fruits.
        workers: Local worker processes (the result does not depend on it).
        provenance: Added to the policy file's provenance (the command line, say).
        log: Called with one line per iteration (``None``: silent).

    Returns:
        The trained policy, the log and the two files' paths.

    Raises:
        InvalidValueError: If there are no worlds, or ``workers`` or ``seed`` is bad.
    """
    if not worlds:
        raise InvalidValueError("worlds: expected at least one world; got none")
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise InvalidValueError(f"workers must be an int >= 1; got {workers!r}")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise InvalidValueError(f"seed must be a non-negative int; got {seed!r}")
    say = log or (lambda _msg: None)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    s = settings
    n_worlds = len(worlds)
    run = _Runner(worlds, workers, s.rewards)
    started = time.perf_counter()

    def fruits(iteration: int, direction: int) -> list[tuple[int, int]]:
        return [
            (e % n_worlds, _trial_seed(seed, 1, iteration, direction, e)) for e in range(s.episodes)
        ]

    held_out = [(k % n_worlds, _trial_seed(seed, 2, k)) for k in range(s.eval_episodes)]
    policy = _initial_policy(s)
    stats = RunningStats(N_OBS)

    # The pilot: the initial policy on iteration 0's fruits starts the statistics.
    pilot = [
        r for batch in run([(policy, fruits(0, k)) for k in range(s.directions)]) for r in batch
    ]
    for _, _, states in pilot:
        stats.update(states)
    theta = renormalised(policy, stats.mean, stats.std())
    policy = policy.with_parameters(theta, stats.mean, stats.std())
    evaluation = _summary([r for b in run([(policy, held_out)]) for r in b])
    curve: list[dict[str, Any]] = [
        {
            "iteration": 0,
            "train": _summary(pilot),
            "eval": evaluation,
            "episodes": run.episodes,
            "seconds": time.perf_counter() - started,
        }
    ]
    say(_line(curve[-1]))
    ars = AugmentedRandomSearch(
        policy.parameters,
        directions=s.directions,
        top=s.top,
        step_size=s.step_size,
        noise=s.noise,
        seed=seed,
    )
    for iteration in range(1, s.iterations + 1):
        deltas = ars.ask()
        plus, minus = ars.candidates(deltas)
        jobs = []
        for k in range(s.directions):
            runs = fruits(iteration, k)
            jobs.append((policy.with_parameters(plus[k]), runs))
            jobs.append((policy.with_parameters(minus[k]), runs))
        batches = run(jobs)
        r_plus = np.array([np.mean([r for r, _, _ in batches[2 * k]]) for k in range(s.directions)])
        r_minus = np.array(
            [np.mean([r for r, _, _ in batches[2 * k + 1]]) for k in range(s.directions)]
        )
        theta = ars.tell(r_plus, r_minus)
        for batch in batches:
            for _, _, states in batch:
                stats.update(states)
        stepped = policy.with_parameters(theta)
        theta = renormalised(stepped, stats.mean, stats.std())
        policy = stepped.with_parameters(theta, stats.mean, stats.std())
        ars.theta = policy.parameters
        entry: dict[str, Any] = {
            "iteration": iteration,
            "train": _summary([r for b in batches for r in b]),
            "episodes": run.episodes,
        }
        if iteration % s.eval_every == 0 or iteration == s.iterations:
            entry["eval"] = _summary([r for b in run([(policy, held_out)]) for r in b])
            entry["episodes"] = run.episodes
        entry["seconds"] = time.perf_counter() - started
        curve.append(entry)
        say(_line(entry))

    seconds = time.perf_counter() - started
    settings_json = {
        k: (dict(v) if isinstance(v, Mapping) else v) for k, v in dataclasses.asdict(s).items()
    }
    meta = {
        "learner": "augmented random search (Mania, Guy & Recht 2018), V2-t",
        "edgecut": __version__,
        "seed": seed,
        "settings": settings_json,
        "worlds": [w.name for w in worlds],
        "episodes": run.episodes,
        "wall_seconds": round(seconds, 1),
        "workers": workers,
        "machine": f"{platform.machine()}, {platform.system()}, Python {platform.python_version()}",
        **dict(provenance or {}),
    }
    policy = dataclasses.replace(policy, provenance=meta)
    policy_path = policy.save(out / "policy.json")
    log_json = {"provenance": meta, "curve": curve}
    log_path = out / "log.json"
    log_path.write_text(json.dumps(log_json, indent=2, sort_keys=True) + "\n")
    return TrainResult(policy, log_json, policy_path, log_path)


def _line(entry: Mapping[str, Any]) -> str:
    train = entry["train"]
    text = (
        f"iteration {entry['iteration']}: training reward {train['reward']:.3f} "
        f"(success {100 * train['success']:.1f} %, {train['n']} episodes)"
    )
    if "eval" in entry:
        text += f"; held out {100 * entry['eval']['success']:.1f} % of {entry['eval']['n']}"
    return text + f"; {entry['episodes']} episodes, {entry['seconds']:.0f} s"
