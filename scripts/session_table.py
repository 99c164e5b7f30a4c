"""The fruit-session table over many worlds: each controller's share of the bound, K a fruit.

Reads the ``ablation.json`` of ``edgecut ablation --segments-per-fruit K --bound --versus
robust`` runs, one per world (``LABEL=PATH``: the row's name and the run's folder or its
``ablation.json``), and prints one Markdown row per world:

* each controller's successes (of ``trials x K`` segments), in the order the runs list them;
* the success bound, and ``robust``'s and the candidate's (``--candidate``, default
  ``memory``) share of it over all segments and over segments 2..K (the bound's own
  ``shares`` and ``later_shares``: successes on segments the bound counts savable over the
  bound, one decimal, with ``+k`` where a controller succeeded beyond it);
* the candidate's first segments against ``robust``'s (it knows nothing yet);
* the candidate against ``robust``: discordant pairs and the clustered test over fruits
  (Durkalski et al. 2003, as the ablation ran it), with the fruit-bootstrap interval;
* torn segments: the candidate's and the paper's controller's.

``--in-sample`` names the rows whose world ``robust`` was tuned on (docs/control.md); they
are marked. ``--json`` writes the rows.

Usage:
    python scripts/session_table.py paper=out/k4/paper world-01=out/k4/world-01 ...
        [--candidate memory] [--in-sample world-01,world-02] [--json rows.json]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any


def _share(shares: dict[str, Any], name: str) -> str:
    s = shares.get(name)
    if not isinstance(s, dict):
        return "-"
    beyond = int(s.get("beyond", 0))
    return f"{100.0 * float(s['share']):.1f} %" + (f" (+{beyond})" if beyond else "")


def load(arg: str) -> tuple[str, dict[str, Any]]:
    """``LABEL=PATH`` as the label and the run's ablation table."""
    label, sep, path = arg.partition("=")
    if not sep or not label or not path:
        raise SystemExit(f"expected LABEL=PATH (a run's folder or ablation.json); got {arg!r}")
    p = Path(path)
    p = p / "ablation.json" if p.is_dir() else p
    if not p.is_file():
        raise SystemExit(f"{label}: {p} does not exist; expected an edgecut ablation run")
    table = json.loads(p.read_text())
    for key in ("rows", "trials", "segments_per_fruit"):
        if key not in table:
            raise SystemExit(f"{label}: {p} has no {key!r}; expected an ablation.json")
    if not isinstance(table.get("success_bound"), dict):
        raise SystemExit(f"{label}: {p} has no success bound; run the ablation with --bound")
    return label, table


def row(label: str, table: dict[str, Any], candidate: str, in_sample: bool) -> dict[str, Any]:
    """One world's row (JSON-safe)."""
    rows, bound = table["rows"], table["success_bound"]
    n = int(table["trials"]) * int(table["segments_per_fruit"])
    out: dict[str, Any] = {
        "world": label + (" (in-sample)" if in_sample else ""),
        "segments": n,
        "success": {name: int(r["success"]) for name, r in rows.items()},
        "torn": {name: int(r["failures"].get("segment_torn", 0)) for name, r in rows.items()},
        "bound": int(bound["bound"]),
        "later_bound": int(next(iter(bound["later_shares"].values()))["bound"])
        if bound.get("later_shares")
        else None,
        "share": {name: _share(bound["shares"], name) for name in rows},
        "later_share": {name: _share(bound.get("later_shares", {}), name) for name in rows},
    }
    cand = rows.get(candidate)
    if cand is not None:
        first = {
            name: next((s["success"] for s in r.get("by_segment", []) if s["segment"] == 0), None)
            for name, r in rows.items()
        }
        out["first_segment"] = {"candidate": first.get(candidate), "robust": first.get("robust")}
        out["versus_robust"] = cand.get("vs_robust_clustered")
    return out


def markdown(rows: list[dict[str, Any]], candidate: str) -> str:
    """The table."""
    names = list(dict.fromkeys(n for r in rows for n in r["success"]))  # every run's, in order
    head = [
        "world", *names, "bound", "`robust` of the bound (all / 2-K)",
        f"`{candidate}` of the bound (all / 2-K)", "first segments: candidate / `robust`",
        f"`{candidate}` against `robust`: b / c; clustered p, difference (95 % CI)",
        f"torn: `{candidate}` / paper",
    ]  # fmt: skip
    lines = ["| " + " | ".join(head) + " |", "|" + " --- |" * len(head)]
    for r in rows:
        vs = r.get("versus_robust")
        test = (
            f"{vs['b']} / {vs['c']}; p = {vs['p']:.2g}, {100 * vs['difference']:+.1f} "
            f"({100 * vs['difference_ci'][0]:+.1f} to {100 * vs['difference_ci'][1]:+.1f}) pts"
            if isinstance(vs, dict)
            else "-"
        )
        first = r.get("first_segment") or {}
        cells = [
            r["world"],
            *(str(r["success"].get(n, "-")) for n in names),
            f"{r['bound']} / {r['segments']}",
            f"{r['share'].get('robust', '-')} / {r['later_share'].get('robust', '-')}",
            f"{r['share'].get(candidate, '-')} / {r['later_share'].get(candidate, '-')}",
            f"{first.get('candidate', '-')} / {first.get('robust', '-')}",
            test,
            f"{r['torn'].get(candidate, '-')} / {r['torn'].get('paper', '-')}",
        ]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    """Print the table (and ``--json`` its rows)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+", help="LABEL=PATH of each world's ablation run.")
    ap.add_argument("--candidate", default="memory", help="The row tested against robust.")
    ap.add_argument("--in-sample", default="", help="Comma-separated labels robust was tuned on.")
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args(argv)
    tuned = {s for s in args.in_sample.split(",") if s}
    loaded = [load(a) for a in args.runs]
    unknown = tuned - {label for label, _ in loaded}
    if unknown:
        raise SystemExit(f"--in-sample names no run: {', '.join(sorted(unknown))}")
    rows = [row(label, t, args.candidate, label in tuned) for label, t in loaded]
    print(markdown(rows, args.candidate))
    if args.json is not None:
        args.json.write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
