"""Augmented random search beside Stable-Baselines3's PPO on ``edgecut/Scoop-v0``.

Both learners train for the same number of environment steps (``--steps``; one step is one
correction, at a segment's end, in paper mode, ``"schedule"`` actions along the boundary
normal) on one world (``--world``, default ``configs/calibrated/world-01.toml``) with the
classifier of its protocol at ``reproduce --quick``'s sizes, then run deterministically on
the same ``--eval`` held-out fruits (trial seeds 10**6 + k, which no training episode
draws). Per repeat (``--repeats``, seeds 0, 1, ...) the held-out success rate and the
training's wall seconds are kept; their medians and the ratios PPO / ARS are printed.

- **ARS**: :class:`edgecut.learn.AugmentedRandomSearch` on the
  :class:`~edgecut.control.LinearPolicy` of ``edgecut learn`` (starting from the paper's law,
  the observation normalised by :class:`~edgecut.learn.RunningStats`), one process,
  ``--directions`` directions of ``--episodes`` fruits each per iteration, until the steps
  are spent;
- **PPO**: ``stable_baselines3.PPO("MlpPolicy", env, seed=repeat)`` with its defaults,
  ``learn(total_timesteps=--steps)``, on the same environment (``pip install "edgecut[rl]"``,
  which pulls torch). Without Stable-Baselines3 the PPO row is skipped, and the line says
  why.

Usage::

    python benchmarks/bench_learners.py [--steps 20000] [--repeats 3] [--eval 64]
        [--world FILE] [--save FILE] [--compare FILE]
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path
from typing import Any

import gymnasium
import numpy as np
from _results import save_and_compare

import edgecut.gym  # noqa: F401  (registers edgecut/Scoop-v0)
from edgecut.config import load_scenario
from edgecut.control import LinearPolicy
from edgecut.learn import AugmentedRandomSearch, RunningStats, prepare_worlds
from edgecut.learn.scoop import renormalised
from edgecut.protocol import QUICK_SIZES

EVAL_BASE = 10**6


def make_env(world: Any) -> Any:
    """The world's ``edgecut/Scoop-v0`` as ``edgecut learn`` trains in it."""
    return gymnasium.make(
        "edgecut/Scoop-v0",
        scenario=world.scenario,
        mode="paper",
        action="schedule",
        direction="radial",
        classifier=world.classifier,
    )


def run(env: Any, act: Any, seed: int) -> tuple[float, int, list[np.ndarray]]:
    """One episode: its reward, steps and observations."""
    obs, _ = env.reset(seed=seed)
    states, total, steps, done = [obs], 0.0, 0, False
    while not done:
        obs, reward, terminated, truncated, _ = env.step(np.array([act(obs)]))
        states.append(obs)
        total += float(reward)
        steps += 1
        done = terminated or truncated
    return total, steps, states


def train_ars(env: Any, steps: int, seed: int, directions: int, episodes: int) -> Any:
    """ARS until ``steps`` environment steps are spent; the policy as ``act(obs) -> u``."""
    policy = LinearPolicy.paper()
    stats = RunningStats(len(policy.weights))
    ars = AugmentedRandomSearch(
        policy.parameters, directions=directions, top=max(1, directions // 2),
        step_size=0.05, noise=0.05, seed=seed,
    )  # fmt: skip
    spent, fruit = 0, 0
    while spent < steps:
        deltas = ars.ask()
        plus, minus = ars.candidates(deltas)
        rewards: list[list[float]] = [[], []]
        for k in range(directions):
            seeds = [seed * 10**5 + fruit + e for e in range(episodes)]
            fruit += episodes
            for side, theta in enumerate((plus[k], minus[k])):
                candidate = policy.with_parameters(theta)
                total = 0.0
                for s in seeds:
                    r, n, states = run(env, candidate, s)
                    total += r
                    spent += n
                    stats.update(np.array(states))
                rewards[side].append(total / episodes)
        stepped = policy.with_parameters(ars.tell(rewards[0], rewards[1]))
        theta = renormalised(stepped, stats.mean, stats.std())
        policy = stepped.with_parameters(theta, stats.mean, stats.std())
        ars.theta = policy.parameters
    return policy


def train_ppo(env: Any, steps: int, seed: int) -> Any:
    """PPO's defaults for ``steps`` steps; the deterministic policy as ``act(obs) -> u``."""
    from stable_baselines3 import PPO

    model = PPO("MlpPolicy", env, seed=seed, verbose=0)
    model.learn(total_timesteps=steps)
    return lambda obs: float(model.predict(obs, deterministic=True)[0][0])


def evaluate(env: Any, act: Any, n: int) -> float:
    """The success rate on the held-out fruits."""
    return float(np.mean([run(env, act, EVAL_BASE + k)[0] for k in range(n)]))


def main() -> None:
    """Train both learners ``--repeats`` times; print the medians and the ratios."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--steps", type=int, default=20000)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--eval", type=int, default=64)
    parser.add_argument("--directions", type=int, default=8)
    parser.add_argument("--episodes", type=int, default=8)
    parser.add_argument("--world", type=Path, default=Path("configs/calibrated/world-01.toml"))
    parser.add_argument("--save", type=Path)
    parser.add_argument("--compare", type=Path)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        (world,) = prepare_worlds(
            [(args.world.stem, load_scenario(args.world))], Path(tmp), seed=0, sizes=QUICK_SIZES
        )
    env = make_env(world)
    run(env, lambda o: 0.0, 0)  # the Numba kernels load from their cache
    learners: dict[str, Any] = {
        "ars": lambda s: train_ars(env, args.steps, s, args.directions, args.episodes)
    }
    try:
        import stable_baselines3  # noqa: F401

        learners["ppo"] = lambda s: train_ppo(env, args.steps, s)
    except ImportError as exc:
        print(
            f"PPO skipped: Stable-Baselines3 is not importable ({exc}); pip install 'edgecut[rl]'"
        )
    rows: dict[str, dict[str, list[float]]] = {k: {"success": [], "seconds": []} for k in learners}
    for repeat in range(args.repeats):
        for name, learn in learners.items():
            t0 = time.perf_counter()
            act = learn(repeat)
            rows[name]["seconds"].append(time.perf_counter() - t0)
            rows[name]["success"].append(evaluate(env, act, args.eval))
    results: dict[str, float] = {}
    print(f"{args.steps} environment steps, {args.repeats} repeats, {args.eval} held-out fruits")
    for name, row in rows.items():
        success, seconds = statistics.median(row["success"]), statistics.median(row["seconds"])
        results[f"{name}_success"], results[f"{name}_seconds"] = success, seconds
        print(
            f"  {name}: held-out success {100 * success:.1f} % (median), {seconds:.1f} s training"
        )
    if "ppo" in rows:
        success = results["ppo_success"] / max(results["ars_success"], 1e-9)
        seconds = results["ppo_seconds"] / results["ars_seconds"]
        print(f"  PPO / ARS: success {success:.2f}x, wall time {seconds:.2f}x")
    save_and_compare(results, args.save, args.compare)


if __name__ == "__main__":
    main()
