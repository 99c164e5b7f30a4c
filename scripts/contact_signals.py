"""How well signals a real arm can read foretell the knife edge entering the peel.

Reads stored trials (:class:`edgecut.store.TrialStore`) and, pooled over the stores given,
prints the ROC AUC of four per-tick signals a controller can compute on a real arm:

- ``belief``: the controller's recorded Pr(peel);
- ``F·d``: the tool force estimated from the joint efforts
  (:func:`edgecut.control.jacobian_force_estimate`) along the correction direction ``d``
  (:class:`edgecut.control.RadialSchedule`: from the nominal pose's edge middle toward the
  fruit's centre);
- ``-(cmd - tool)·d``: the tool tracking error (tool-frame origins) against ``d``;
- ``lag - median``: the lag along the path ``(cmd - tool)·t`` (``t`` the unit tangent of
  the nominal path) minus its median over the store's trials at the same tick index (a
  label-free baseline a controller could learn from earlier trials on the same path).

Ground truth is the stored simulator truth only (no edge depth is rebuilt): a tick is *in
the peel* when ``truth["medium"]`` is peel or ``truth["peel_depth"] > 0``; tick 0 is never
counted. Two questions, on ticks from a trial's first snapshot on (before it the belief is
only the prior); control ticks are ``control_dt`` apart (10 ms):

(a) entry: positives are the ``--window`` (50 ms, 5 ticks) before the first entry into the
    peel of every trial that enters, whatever its outcome; negatives are the ticks of
    successful trials outside the peel and not in such a window before any of their
    entries.
(b) fatal: positives are the ticks of the fatal in-peel spell of ``stuck_in_peel`` trials
    (the in-peel run that lasts to the trial's last tick, that tick excluded); negatives
    are the in-peel ticks of successful trials. The oracle row scores (b) by the true peel
    depth.

Both comparisons are phase-matched: negatives are weighted so that their distribution
over the path's segments (between consecutive snapshots) matches the positives'. An AUC
above 0.5 means the signal is higher toward the peel. Counts are ticks (unweighted). The
one-off analysis this condenses binned the phase by 21-tick blocks rather than by snapshot
segments; with its bins the AUCs here agree with it to the third decimal, with these they
differ by up to 0.005.

Usage:
    python scripts/contact_signals.py STORE [STORE ...] [--config TOML ...]
        [--every-n-trials 1] [--window 0.05]

Each store's scenario is the TOML given by ``--config`` (one per store, same order) or,
by default, the one under ``configs/calibrated/`` or ``configs/`` whose config hash is the
store's. Example (the "wall" worlds):
    python scripts/contact_signals.py /tmp/final3/world-0{1,6,7}/store/paired_robust
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("NUMBA_NUM_THREADS", "1")

import numpy as np  # noqa: E402
from sklearn.metrics import roc_auc_score  # noqa: E402

from edgecut.config import load_scenario  # noqa: E402
from edgecut.control import RadialSchedule, jacobian_force_estimate  # noqa: E402
from edgecut.robot import Pose, RobotState, pr2_right_arm  # noqa: E402
from edgecut.robot.knife import PARING_KNIFE  # noqa: E402
from edgecut.store import TrialStore  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
CONFIG_GLOBS = ("configs/calibrated/*.toml", "configs/*.toml")
PEEL = 2  # truth["medium"] code of the peel
SIGNALS = ("belief", "F·d", "-(cmd - tool)·d", "lag - median")


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.einsum("ij,ij->i", a, b)


def find_config(store: TrialStore, path: str) -> str:
    """The scenario file under configs/ whose hash is the store's."""
    for pattern in CONFIG_GLOBS:
        for toml in sorted(REPO.glob(pattern)):
            if load_scenario(toml).config_hash() == store.config_hash:
                return str(toml)
    sys.exit(f"{path}: no {' or '.join(CONFIG_GLOBS)} has config hash {store.config_hash}")


def trial_rows(store_path: str, config: str | None, every: int) -> list[dict]:
    """Per trial: the signals, the in-peel mask, the segment of each tick, the outcome."""
    store = TrialStore(store_path, mode="r")
    scenario = load_scenario(config or find_config(store, store_path))
    if scenario.config_hash() != store.config_hash:
        sys.exit(
            f"{store_path}: the store's config hash is {store.config_hash}; "
            f"{config} has {scenario.config_hash()}"
        )
    sched = RadialSchedule(scenario.fruit.center, tool_point=PARING_KNIFE.edge_mid_in_tool)
    force = jacobian_force_estimate(pr2_right_arm())
    rows = []
    for i in sorted(store.indices())[::every]:
        r = store.read(i)
        d = np.array([sched.direction(0.0, tool_pose=p) for p in r.nominal])
        tan = np.gradient(r.nominal[:, :3], r.t, axis=0)
        tan /= np.maximum(np.linalg.norm(tan, axis=1, keepdims=True), 1e-12)
        states = zip(r.t, r.q, r.dq, r.effort, r.tool, strict=True)
        f = np.array([force(RobotState(*x[:4], Pose.from_array(x[4]), 0)) for x in states])
        err = r.commanded[:, :3] - r.tool[:, :3]
        in_peel = (r.truth["medium"] == PEEL) | (r.truth["peel_depth"] > 0)
        in_peel[0] = False
        snaps = r.snapshot_ticks[r.snapshot_ticks >= 0]
        sig = {"belief": r.belief, "F·d": _dot(f, d), "-(cmd - tool)·d": -_dot(err, d)}
        sig["lag"] = _dot(err, tan)
        rows.append(
            {
                "sig": sig,
                "in_peel": in_peel,
                "peel_depth": np.asarray(r.truth["peel_depth"], dtype=float),
                "segment": np.searchsorted(snaps, np.arange(r.n_ticks), side="right"),
                "first": int(snaps[0]) if len(snaps) else r.n_ticks,
                "outcome": r.outcome,
                "dt": scenario.physics.control_dt,
            }
        )
    if not rows:
        sys.exit(f"{store_path}: no trials")
    # the lag's per-tick-index median over this store's trials (no labels used)
    lag = np.full((len(rows), max(len(row["in_peel"]) for row in rows)), np.nan)
    for j, row in enumerate(rows):
        lag[j, : len(row["in_peel"])] = row["sig"]["lag"]
    median = np.nanmedian(lag, axis=0)
    for row in rows:
        row["sig"]["lag - median"] = row["sig"]["lag"] - median[: len(row["in_peel"])]
    return rows


def runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """(start, end exclusive) of the runs of True."""
    step = np.diff(np.concatenate(([0], mask.astype(int), [0])))
    return list(zip(np.flatnonzero(step == 1), np.flatnonzero(step == -1), strict=True))


def tick_sets(rows: list[dict], pre: int) -> dict[str, list[tuple[int, np.ndarray]]]:
    """(trial, tick indices) of the positives and negatives of (a) entry and (b) fatal."""
    sets: dict[str, list[tuple[int, np.ndarray]]] = {k: [] for k in ("a+", "a-", "b+", "b-")}
    for j, row in enumerate(rows):
        n, spells = len(row["in_peel"]), runs(row["in_peel"])
        counted = np.arange(n) >= row["first"]
        near = row["in_peel"].copy()
        for start, _ in spells:
            near[max(0, start - pre) : start] = True
        if spells:
            before = np.zeros(n, bool)
            before[max(0, spells[0][0] - pre) : spells[0][0]] = True
            sets["a+"].append((j, np.flatnonzero(before & counted)))
        if row["outcome"] == "success":
            sets["a-"].append((j, np.flatnonzero(counted & ~near)))
            sets["b-"].append((j, np.flatnonzero(counted & row["in_peel"])))
        elif row["outcome"] == "stuck_in_peel" and spells and spells[-1][1] == n:
            sets["b+"].append((j, np.arange(max(spells[-1][0], row["first"]), n - 1)))
    return sets


def gather(rows: list[dict], ticks: list[tuple[int, np.ndarray]], key: str) -> np.ndarray:
    out = [rows[j]["sig"][key][k] if key in rows[j]["sig"] else rows[j][key][k] for j, k in ticks]
    return np.concatenate(out) if out else np.empty(0)


def matched_auc(rows: list[dict], pos: list, neg: list, key: str) -> float:
    """AUC with the negatives weighted to the positives' distribution over segments."""
    sp, sn = gather(rows, pos, "segment"), gather(rows, neg, "segment")
    bins = max(sp.max(initial=0), sn.max(initial=0)) + 1
    cp, cn = np.bincount(sp, minlength=bins), np.bincount(sn, minlength=bins)
    weight = np.divide(cp, cn, out=np.zeros(bins), where=cn > 0)[sn]
    x = np.concatenate([gather(rows, pos, key), gather(rows, neg, key)])
    y = np.concatenate([np.ones(len(sp)), np.zeros(len(sn))])
    w = np.concatenate([np.ones(len(sp)), weight])
    ok = np.isfinite(x)
    if not (y[ok].any() and (w[ok] * (1 - y[ok])).sum() > 0):
        return float("nan")
    return float(roc_auc_score(y[ok], x[ok], sample_weight=w[ok]))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("stores", nargs="+", help="TrialStore directories, pooled")
    ap.add_argument("--config", action="append", help="scenario TOML per store, in order")
    ap.add_argument("--every-n-trials", type=int, default=1, help="read every n-th trial")
    ap.add_argument("--window", type=float, default=0.05, help="s before the first entry")
    args = ap.parse_args()
    if args.every_n_trials < 1:
        ap.error(f"--every-n-trials must be at least 1; got {args.every_n_trials}")
    if args.config and len(args.config) != len(args.stores):
        ap.error(f"--config given {len(args.config)} times for {len(args.stores)} stores")
    t0 = time.perf_counter()
    rows: list[dict] = []
    for k, path in enumerate(args.stores):
        rows += trial_rows(path, args.config[k] if args.config else None, args.every_n_trials)
    pre = max(1, round(args.window / rows[0]["dt"]))
    sets = tick_sets(rows, pre)
    n = {k: sum(len(t) for _, t in v) for k, v in sets.items()}
    stuck = sum(row["outcome"] == "stuck_in_peel" for row in rows)
    ms = f"{pre * rows[0]['dt'] * 1e3:.0f} ms"
    print(
        f"| signal | (a) {ms} before 1st peel entry vs success ticks outside the peel "
        "| (b) fatal in-peel spell vs in-peel ticks of successes |"
    )
    print("|---|---|---|")
    for key in SIGNALS:
        a = matched_auc(rows, sets["a+"], sets["a-"], key)
        b = matched_auc(rows, sets["b+"], sets["b-"], key)
        print(f"| {key} | {a:.2f} | {b:.2f} |")
    oracle = matched_auc(rows, sets["b+"], sets["b-"], "peel_depth")
    print(f"| oracle: true peel depth | – | {oracle:.2f} |")
    print(f"| ticks: positive / negative | {n['a+']} / {n['a-']} | {n['b+']} / {n['b-']} |")
    print(
        f"\n{len(rows)} trials, {stuck} stuck_in_peel ({len(sets['b+'])} with a fatal spell), "
        f"{len(sets['a+'])} entering the peel; {time.perf_counter() - t0:.0f} s"
    )


if __name__ == "__main__":
    main()
