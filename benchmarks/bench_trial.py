"""Real-time factor of a whole open-loop trial against raw ``mj_step`` of the same model.

The real-time factor (RTF) is simulated seconds per CPU second of this one process
(``time.process_time()``, so other load on the machine does not count against it); wall
time (``time.perf_counter()``) is reported beside it. Measured in one run, on the paper's
scenario in a copy with ``on_failure = "continue"`` (so that every trial runs its whole path
and its settle; a trial stuck in the peel would otherwise stop early):

- **trial (compiled)**: ``edgecut.trial.run_trial(env, dmp, seed=s)`` in
  ``CuttingEnv(scenario)`` (``physics="compiled"``), for seeds ``--seed`` ..
  ``--seed + --trials - 1``, each timed whole: reset (fruit, start IK, settle), the DMP
  (``CartesianDMP(**scenario.nominal.model_dump())`` fitted to ``env.demonstration()``), the
  IK per tick, the physics and the recording;
- **raw mj_step**: ``mujoco.mj_step`` of the same compiled model (``env.model``) in a Python
  loop on a fresh ``MjData``, started from the state of the same seed's trial (the env is
  reset with that seed, its ``qpos`` copied in, ``mj_forward``), for as many physics steps
  as that trial simulated; no control, no tissue, no sensor: the floor the world is held to;
- **trial (python)**, with ``--python``: the same trials in
  ``CuttingEnv(scenario, physics="python")``, the pure-Python reference physics step.

A trial's simulated time is ``record.t[-1] - record.t[0]``: its ``n_ticks - 1`` control
periods of ``env.control_dt`` after the recorded start (the start tick is the state after
reset, not a step). The raw loop runs ``round(that / env.model.opt.timestep)`` steps.

Each world runs one untimed trial first (seed ``--seed``), and the raw loop one untimed
trial's worth of steps: the compiled world compiles its kernels, or loads them from
Numba's cache, on first use, and that is not what is measured. Medians over the timed
trials are printed, with the ratio trial RTF / raw mj_step RTF (the goal: >= 0.25) and,
with ``--python``, the speedup compiled / python; then the outcomes per world and, with
``--python``, whether both worlds gave the same outcome seed by seed. ``--save FILE``
writes the medians as JSON and ``--compare FILE`` prints the ratio to a saved run.

Usage::

    python benchmarks/bench_trial.py [--trials 10] [--seed 0] [--python]
        [--save FILE] [--compare FILE]
"""

from __future__ import annotations

import argparse
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np
from _results import save_and_compare

from edgecut.dmp import CartesianDMP
from edgecut.sim import CuttingEnv
from edgecut.trial import TrialRecord, run_trial


@dataclass
class Timing:
    """Per-run simulated seconds, CPU seconds and wall seconds of one measurement."""

    name: str
    sim_s: list[float] = field(default_factory=list)
    cpu_s: list[float] = field(default_factory=list)
    wall_s: list[float] = field(default_factory=list)

    def add(self, sim_s: float, cpu_s: float, wall_s: float) -> None:
        """Record one run."""
        self.sim_s.append(sim_s)
        self.cpu_s.append(cpu_s)
        self.wall_s.append(wall_s)

    @property
    def rtf(self) -> float:
        """Median over runs of simulated seconds per CPU second."""
        return float(np.median(np.asarray(self.sim_s) / np.asarray(self.cpu_s)))

    @property
    def cpu(self) -> float:
        """Median CPU seconds per run."""
        return float(np.median(self.cpu_s))

    @property
    def wall(self) -> float:
        """Median wall seconds per run."""
        return float(np.median(self.wall_s))

    def row(self) -> str:
        """One line of the table."""
        return (
            f"{self.name:<20} {self.rtf:10.2f}x {self.cpu:12.3f} {self.wall:12.3f}"
            f" {float(np.median(self.sim_s)):10.2f}"
        )


HEADER = f"{'':<20} {'median RTF':>11} {'CPU s/trial':>12} {'wall s/trial':>12} {'sim s':>10}"


def simulated_seconds(record: TrialRecord) -> float:
    """Simulated time of a trial: from its recorded start to its last tick."""
    return float(record.t[-1] - record.t[0])


def time_trials(
    env: CuttingEnv, dmp: CartesianDMP, seeds: list[int], name: str
) -> tuple[Timing, dict[int, str]]:
    """Time ``run_trial`` per seed after one untimed trial; the outcome per seed."""
    run_trial(env, dmp, seed=seeds[0])  # warm-up: compiles or loads the Numba cache
    timing = Timing(name)
    outcomes: dict[int, str] = {}
    for s in seeds:
        c0, w0 = time.process_time(), time.perf_counter()
        record = run_trial(env, dmp, seed=s)
        cpu, wall = time.process_time() - c0, time.perf_counter() - w0
        timing.add(simulated_seconds(record), cpu, wall)
        outcomes[s] = record.outcome
    return timing, outcomes


def raw_start(env: CuttingEnv, seed: int) -> tuple[mujoco.MjModel, mujoco.MjData]:
    """A fresh ``MjData`` of ``env.model`` at the start of the trial of ``seed``."""
    env.reset(seed=seed)
    model = env.model
    data = mujoco.MjData(model)
    data.qpos[:] = env.data.qpos
    mujoco.mj_forward(model, data)
    return model, data


def run_raw(model: mujoco.MjModel, data: mujoco.MjData, n_steps: int) -> None:
    step = mujoco.mj_step
    for _ in range(n_steps):
        step(model, data)


def time_raw(env: CuttingEnv, seeds: list[int], sim_s: list[float], name: str) -> Timing:
    """Time ``n`` raw ``mj_step`` calls per seed, ``n`` the steps of that seed's trial."""
    timestep = env.model.opt.timestep
    steps = [int(round(s / timestep)) for s in sim_s]
    run_raw(*raw_start(env, seeds[0]), steps[0])  # warm-up
    timing = Timing(name)
    for s, n in zip(seeds, steps, strict=True):
        model, data = raw_start(env, s)  # not timed
        c0, w0 = time.process_time(), time.perf_counter()
        run_raw(model, data, n)
        cpu, wall = time.process_time() - c0, time.perf_counter() - w0
        timing.add(n * timestep, cpu, wall)
    return timing


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=10, help="timed trials per world")
    parser.add_argument("--seed", type=int, default=0, help="first trial seed")
    parser.add_argument(
        "--python", action="store_true", help="also the pure-Python physics step (slow)"
    )
    parser.add_argument("--save", type=Path, help="write the medians to this JSON file")
    parser.add_argument("--compare", type=Path, help="compare with a JSON file of --save")
    args = parser.parse_args()
    if args.trials < 1:
        parser.error("--trials must be at least 1")

    base = CuttingEnv()
    scenario = base.scenario.model_copy(update={"on_failure": "continue"})
    env = CuttingEnv(scenario)
    demo = env.demonstration()
    dmp = CartesianDMP(**scenario.nominal.model_dump()).fit(demo.t, demo.poses)
    seeds = list(range(args.seed, args.seed + args.trials))
    n_sub = int(round(env.control_dt / env.model.opt.timestep))

    compiled, compiled_out = time_trials(env, dmp, seeds, "trial (compiled)")
    raw = time_raw(env, seeds, compiled.sim_s, "raw mj_step")
    python = python_out = None
    if args.python:
        py_env = CuttingEnv(scenario, physics="python")
        python, python_out = time_trials(py_env, dmp, seeds, "trial (python)")

    print(
        f"scenario {scenario.name!r} (on_failure='continue'): control_dt {env.control_dt} s = "
        f"{n_sub} physics steps of {env.model.opt.timestep} s; {args.trials} timed trials per "
        f"world, seeds {seeds[0]}..{seeds[-1]}, each after one untimed warm-up; "
        f"RTF = simulated s / CPU s (process_time), median over trials"
    )
    print(HEADER)
    for timing in (compiled, raw, python):
        if timing is not None:
            print(timing.row())
    ratio = compiled.rtf / raw.rtf
    verdict = "met" if ratio >= 0.25 else "NOT met"
    print(f"trial RTF / raw mj_step RTF: {ratio:.3f} (goal >= 0.25: {verdict})")
    results: dict[str, float] = {
        "trial_rtf": compiled.rtf,
        "trial_cpu_s": compiled.cpu,
        "trial_wall_s": compiled.wall,
        "raw_rtf": raw.rtf,
        "raw_cpu_s": raw.cpu,
        "ratio": ratio,
    }
    if python is not None:
        speedup = compiled.rtf / python.rtf
        print(f"speedup compiled / python (RTF): {speedup:.1f}x")
        results.update(python_rtf=python.rtf, python_cpu_s=python.cpu, speedup=speedup)
    print(f"outcomes, compiled: {dict(Counter(compiled_out.values()))}")
    if python_out is not None:
        print(f"outcomes, python:   {dict(Counter(python_out.values()))}")
        differ = {
            s: (compiled_out[s], python_out[s]) for s in seeds if compiled_out[s] != python_out[s]
        }
        if differ:
            n = f"{len(differ)} of {len(seeds)}"
            print(f"outcomes differ on {n} seeds, (compiled, python) by seed: {differ}")
        else:
            print(f"outcomes the same on all {len(seeds)} seeds")
    save_and_compare(results, args.save, args.compare)


if __name__ == "__main__":
    main()
