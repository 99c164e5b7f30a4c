"""Time the simulated world: ``CuttingEnv.step`` against raw ``mj_step``, and whole trials.

Three measurements in one run, on the paper's scenario:

- **full world**: ``CuttingEnv.step(q_target)`` along the targets of an open-loop trial
  (PID at 1 kHz, tissue law, effort sensor, outcome check), reported per control step and
  per physics step;
- **raw MuJoCo**: ``mujoco.mj_step`` of the same compiled model (``env.model``) on a fresh
  ``MjData`` from the same start, timed in batches of one control period, reported per
  physics step; the ratio full / raw is what the Python around the physics costs;
- **trials**: ``edgecut.trial.run_trial(env, dmp, seed=s)`` with a
  ``CartesianDMP(n_basis=30, scaling="robust")`` fitted to ``env.demonstration()``, in a
  copy of the scenario with ``on_failure = "continue"`` so that every trial runs its whole
  path (a trial stuck in the peel would otherwise stop early); reported as trials per
  second and the time of one trial of the demonstration's duration.

``--profile`` adds the top cProfile entries of ``CuttingEnv.step`` (by own time), to see
where the Python time goes. ``--save FILE`` writes the medians as JSON and ``--compare
FILE`` prints the ratio to a saved run.

Usage::

    python benchmarks/bench_sim.py [--steps 500] [--warmup 50] [--trials 5] [--profile]
"""

from __future__ import annotations

import argparse
import cProfile
import io
import pstats
import time
from pathlib import Path

import mujoco
import numpy as np
from _results import save_and_compare

from edgecut.dmp import CartesianDMP
from edgecut.sim import CuttingEnv
from edgecut.trial import run_trial


def percentiles(times_us: np.ndarray) -> tuple[float, float, float]:
    p50, p95, p99 = np.percentile(times_us, [50, 95, 99])
    return float(p50), float(p95), float(p99)


def line(name: str, times_us: np.ndarray, unit: str) -> str:
    p50, p95, p99 = percentiles(times_us)
    return f"{name:<34} median {p50:8.2f} µs   p95 {p95:8.2f} µs   p99 {p99:8.2f} µs   per {unit}"


def trial_targets(env: CuttingEnv, dmp: CartesianDMP, seed: int) -> np.ndarray:
    """The joint targets an open-loop trial sends, (N, 7)."""
    record = run_trial(env, dmp, seed=seed)
    return record.q_target[1:]


def time_env(env: CuttingEnv, targets: np.ndarray, seed: int, warmup: int) -> np.ndarray:
    """Wall time (µs) of each ``env.step`` along ``targets`` after ``warmup`` steps."""
    env.reset(seed=seed)
    times = np.empty(len(targets))
    clock = time.perf_counter_ns
    for i, target in enumerate(targets):
        t0 = clock()
        env.step(target)
        times[i] = (clock() - t0) * 1e-3
    return times[warmup:]


def time_raw(env: CuttingEnv, n_control: int, seed: int, warmup: int) -> np.ndarray:
    """Wall time (µs) of one control period of raw ``mj_step`` calls on a fresh MjData."""
    env.reset(seed=seed)
    model = env.model
    data = mujoco.MjData(model)
    data.qpos[:] = env.data.qpos  # the same start as the env's
    mujoco.mj_forward(model, data)
    n_sub = int(round(env.control_dt / model.opt.timestep))
    times = np.empty(n_control)
    clock = time.perf_counter_ns
    step = mujoco.mj_step
    for i in range(n_control):
        t0 = clock()
        for _ in range(n_sub):
            step(model, data)
        times[i] = (clock() - t0) * 1e-3
    return times[warmup:]


def profile_env(env: CuttingEnv, targets: np.ndarray, seed: int, top: int) -> str:
    env.reset(seed=seed)
    profiler = cProfile.Profile()
    profiler.enable()
    for target in targets:
        env.step(target)
    profiler.disable()
    out = io.StringIO()
    stats = pstats.Stats(profiler, stream=out).strip_dirs()
    stats.sort_stats("tottime").print_stats(top)
    return out.getvalue()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=500, help="timed control steps")
    parser.add_argument("--warmup", type=int, default=50, help="untimed control steps first")
    parser.add_argument("--trials", type=int, default=5, help="timed full trials")
    parser.add_argument("--seed", type=int, default=0, help="first trial seed")
    parser.add_argument("--profile", action="store_true", help="cProfile CuttingEnv.step")
    parser.add_argument("--top", type=int, default=25, help="profile entries to print")
    parser.add_argument("--save", type=Path, help="write the medians to this JSON file")
    parser.add_argument("--compare", type=Path, help="compare with a JSON file of --save")
    args = parser.parse_args()

    env = CuttingEnv()
    scenario = env.scenario.model_copy(update={"on_failure": "continue"})
    full_env = CuttingEnv(scenario)
    demo = env.demonstration()
    dmp = CartesianDMP(n_basis=30, scaling="robust").fit(demo.t, demo.poses)
    n_sub = int(round(env.control_dt / env.model.opt.timestep))

    targets = trial_targets(full_env, dmp, args.seed)
    n = args.steps + args.warmup
    reps = int(np.ceil(n / len(targets)))
    targets = np.concatenate([targets] * reps)[:n]
    env_us = time_env(env, targets, args.seed, args.warmup)
    raw_us = time_raw(env, n, args.seed, args.warmup)

    run_trial(full_env, dmp, seed=args.seed)  # warm-up
    trial_s = []
    ticks = []
    outcomes: dict[str, int] = {}
    for s in range(args.seed, args.seed + args.trials):
        t0 = time.perf_counter()
        record = run_trial(full_env, dmp, seed=s)
        trial_s.append(time.perf_counter() - t0)
        ticks.append(record.n_ticks)
        outcomes[record.outcome] = outcomes.get(record.outcome, 0) + 1
    trial_med = float(np.median(trial_s))
    ticks_med = int(np.median(ticks))

    print(
        f"CuttingEnv, scenario {env.scenario.name!r}: control_dt {env.control_dt} s = {n_sub} "
        f"physics steps of {env.model.opt.timestep} s; {args.steps} timed control steps "
        f"(after {args.warmup} warm-up)"
    )
    print(line("full world (CuttingEnv.step)", env_us, "control step"))
    print(line("full world", env_us / n_sub, "physics step"))
    print(line("raw mj_step (same model)", raw_us / n_sub, "physics step"))
    ratio = float(np.median(env_us) / np.median(raw_us))
    print(f"ratio full / raw: {ratio:.2f}x (median)")
    steps_per_s = 1e6 / float(np.median(env_us / n_sub))
    raw_per_s = 1e6 / float(np.median(raw_us / n_sub))
    print(
        f"physics steps per second: full world {steps_per_s:,.0f}, raw mj_step {raw_per_s:,.0f}; "
        f"real-time factor of the full world {steps_per_s * env.model.opt.timestep:.1f}x"
    )
    duration = ticks_med * env.control_dt
    print(
        f"trials (run_trial, open loop, on_failure='continue'): {args.trials} timed, median "
        f"{trial_med:.3f} s for {ticks_med} ticks ({duration:.2f} s simulated: the "
        f"{dmp.tau_:.1f} s path and its settle), {1.0 / trial_med:.2f} trials/s; "
        f"outcomes {outcomes}"
    )
    results = {
        "env_step_us": float(np.median(env_us)),
        "physics_step_us": float(np.median(env_us / n_sub)),
        "raw_physics_step_us": float(np.median(raw_us / n_sub)),
        "ratio": ratio,
        "trial_s": trial_med,
    }
    save_and_compare(results, args.save, args.compare)
    if args.profile:
        print(f"\ncProfile of {len(targets)} CuttingEnv.step calls, by own time:")
        print(profile_env(env, targets, args.seed, args.top))


if __name__ == "__main__":
    main()
