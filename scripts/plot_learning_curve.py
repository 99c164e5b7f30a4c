"""The learning curve of ``edgecut learn``: success per iteration, training and held out.

Reads the ``log.json`` that ``edgecut learn --out OUT`` writes beside its policy and draws,
against the environment episodes spent, the success rate of each iteration's training
rollouts (every candidate ``θ ± ν δ`` on that iteration's fruits) and of the policy on the
fixed held-out fruits where it was evaluated, with Wilson 95 % intervals on the latter.
Prints one line per evaluation.

Usage::

    python scripts/plot_learning_curve.py OUT/log.json docs/control/ars-learning-curve.png
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from edgecut.stats import wilson_interval  # noqa: E402


def main() -> None:
    """Draw the curve of ``LOG`` into ``FIGURE``."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("log", type=Path)
    parser.add_argument("figure", type=Path)
    args = parser.parse_args()
    curve = json.loads(args.log.read_text())["curve"]
    fig, ax = plt.subplots(figsize=(6.4, 3.6))
    x = [e["episodes"] for e in curve]
    ax.plot(x, [100 * e["train"]["success"] for e in curve], "o-", ms=3, label="training rollouts")
    evals = [e for e in curve if "eval" in e]
    for e in evals:
        n = e["eval"]["n"]
        k = round(e["eval"]["success"] * n)
        lo, hi = wilson_interval(k, n)
        ax.errorbar(
            e["episodes"], 100 * k / n, yerr=[[100 * (k / n - lo)], [100 * (hi - k / n)]],
            fmt="s", color="C1", capsize=3, label="held out" if e is evals[0] else None,
        )  # fmt: skip
        print(
            f"iteration {e['iteration']}: held-out success {k}/{n} "
            f"({100 * lo:.1f}-{100 * hi:.1f} %), {e['episodes']} episodes, {e['seconds']:.0f} s"
        )
    ax.set_xlabel("environment episodes (trials)")
    ax.set_ylabel("success (%)")
    ax.set_title("edgecut learn: ARS on the posterior ensemble")
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(args.figure, dpi=120)
    print(f"wrote {args.figure}")


if __name__ == "__main__":
    main()
