"""The controllers across a posterior ensemble of worlds: the table and the figure.

``edgecut ensemble --json FILE`` (:func:`edgecut.protocol.run_ensemble`) runs the paper's
protocol and the paired fruits on each world of the calibration's ensemble (and on any
scenario file) and writes one row per world (:func:`write_ensemble`): successes of open
loop, the paper's and the improved controller on the same fruits, McNemar's exact tests
between them, torn segments, the success bound and Table I.
:func:`load_ensemble` reads such a file (checked), :func:`ensemble_table` makes the
report's table of it (successes with Wilson 95 % intervals), :func:`ensemble_markdown`
the Markdown of ``docs/control.md`` and :func:`plot_ensemble` its figure. The report of a
reproduce run shows it when the run's folder holds ``ensemble.json``.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from edgecut.exceptions import InvalidValueError
from edgecut.report.tabular import TextTable, cells_of
from edgecut.stats import wilson_interval

__all__ = [
    "ENSEMBLE_FILE",
    "ensemble_markdown",
    "ensemble_table",
    "load_ensemble",
    "plot_ensemble",
    "write_ensemble",
]

ENSEMBLE_FILE = "ensemble.json"
"""The name the report looks for in a reproduce run's folder."""

_COUNTS = ("n", "open_loop", "paper", "improved", "early_paper")


def _check_row(row: Any, where: str) -> dict[str, Any]:
    if not isinstance(row, Mapping):
        raise InvalidValueError(f"{where} must be a JSON object; got {type(row).__name__}")
    if not isinstance(row.get("world"), str) or not isinstance(row.get("improved_name"), str):
        raise InvalidValueError(f"{where} needs 'world' and 'improved_name' strings")
    for key in _COUNTS:
        v = row.get(key)
        if isinstance(v, bool) or not isinstance(v, int) or v < 0:
            raise InvalidValueError(f"{where}: '{key}' must be an int >= 0; got {v!r}")
    n = row["n"]
    if n < 1 or max(row[k] for k in _COUNTS[1:]) > n:
        raise InvalidValueError(f"{where}: counts must lie in [0, n] with n >= 1; got n = {n}")
    for key in ("paper_vs_open", "improved_vs_paper"):
        test = row.get(key)
        if not isinstance(test, Mapping) or not all(
            isinstance(test.get(k), int | float) and not isinstance(test.get(k), bool)
            for k in ("b", "c", "p")
        ):
            raise InvalidValueError(f"{where}: '{key}' must be {{'b': int, 'c': int, 'p': float}}")
    bound = row.get("bound")
    if (
        not isinstance(bound, Mapping)
        or not isinstance(bound.get("bound"), int)
        or bound["bound"] < 1
    ):
        raise InvalidValueError(f"{where}: 'bound' must hold the success bound, an int >= 1")
    torn = row.get("torn")
    names = ("open_loop", "paper", row["improved_name"])
    if not isinstance(torn, Mapping) or not all(isinstance(torn.get(k), int) for k in names):
        raise InvalidValueError(f"{where}: 'torn' must count each of {list(names)}")
    t1 = row.get("table1_test")
    if not isinstance(t1, int | float) or not 0.0 <= float(t1) <= 1.0:
        raise InvalidValueError(f"{where}: 'table1_test' must be a fraction in [0, 1]; got {t1!r}")
    return dict(row)


def write_ensemble(rows: Sequence[Mapping[str, Any]], path: str | Path) -> Path:
    """Write the rows as an ensemble file (``edgecut ensemble --json``): a JSON list."""
    p = Path(path)
    p.write_text(json.dumps(list(rows), indent=1) + "\n")
    return p


def load_ensemble(path: str | Path) -> list[dict[str, Any]]:
    """The rows of an ensemble file (``edgecut ensemble --json``), checked.

    Raises:
        InvalidValueError: Naming the file (and the row and key) if it cannot be read, is
            not JSON, is not a non-empty list of rows, or a row lacks what the table needs.
    """
    p = Path(path)
    try:
        data = json.loads(p.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise InvalidValueError(f"ensemble file {str(p)!r} must be readable JSON: {exc}") from None
    if not isinstance(data, list) or not data:
        raise InvalidValueError(
            f"ensemble file {str(p)!r} must hold a non-empty list of world rows; got "
            f"{type(data).__name__}"
        )
    return [_check_row(r, f"ensemble file {str(p)!r}, row {i}") for i, r in enumerate(data)]


def _ci(k: int, n: int) -> str:
    lo, hi = wilson_interval(k, n)
    return f"{k} ({100 * lo:.0f}-{100 * hi:.0f} %)"


TUNED_ON: dict[str, tuple[str, ...]] = {
    "robust": tuple(f"calibrated/world-{i:02d}.toml" for i in range(1, 9)),
}
"""The shipped scenario files (under ``configs/``) each controller's gains were tuned on
(``robust``: ``configs/calibrated/world-*.toml`` by CMA-ES, ``scripts/tune_controller.py``):
its rows in those worlds are in-sample."""

_TUNED_HASHES: dict[str, frozenset[str]] = {}


def tuned_hashes(controller: str) -> frozenset[str]:
    """The one-segment configuration hashes of the worlds ``controller`` was tuned on."""
    if controller not in _TUNED_HASHES:
        from edgecut.config import config_dir, load_scenario, with_segments_per_fruit

        _TUNED_HASHES[controller] = frozenset(
            with_segments_per_fruit(load_scenario(config_dir() / f), 1).config_hash()
            for f in TUNED_ON.get(controller, ())
        )
    return _TUNED_HASHES[controller]


def world_label(r: Mapping[str, Any]) -> str:
    """The row's world, marked ``(in-sample)`` where the improved controller was tuned on it.

    By the world's physics (``world_hash``), whatever its file is called: another
    calibration's ``world-01.toml`` is not ``configs/calibrated/world-01.toml``. A row
    written before rows carried the hash falls back to the file names the tuning used.
    """
    world, name = str(r["world"]), str(r["improved_name"])
    if r.get("world_hash") is not None:
        tuned = str(r["world_hash"]) in tuned_hashes(name)
    else:
        tuned = bool(TUNED_ON.get(name)) and world in {Path(f).stem for f in TUNED_ON.get(name, ())}
    return f"{world} (in-sample)" if tuned else world


def _split(r: Mapping[str, Any]) -> tuple[int, int] | None:
    """The improved controller's successes on the fruits the bound counts savable, and beyond.

    ``None`` for a row written before the bound kept them (``bound.shares``).
    """
    share = r["bound"].get("shares", {}).get(r["improved_name"])
    if not isinstance(share, Mapping):
        return None
    return int(share["savable"]), int(share["beyond"])


def share_text(savable: int, beyond: int, bound: int) -> str:
    """A share of the bound: ``savable / bound`` to one decimal, the successes beyond beside."""
    return f"{100 * savable / bound:.1f} % (+{beyond} beyond)"


def _cols(r: Mapping[str, Any]) -> list[str]:
    po, ip, torn = r["paper_vs_open"], r["improved_vs_paper"], r["torn"]
    n, b = r["n"], r["bound"]["bound"]
    split = _split(r)
    return [
        _ci(r["open_loop"], n),
        _ci(r["paper"], n),
        _ci(r["improved"], n),
        "— (no split: an earlier bound)" if split is None else share_text(*split, b),
        f"{po['b']} / {po['c']}, {float(po['p']):.2g}",
        f"{ip['b']} / {ip['c']}, {float(ip['p']):.2g}",
        f"{torn['open_loop']} / {torn['paper']} / {torn[r['improved_name']]}",
        str(r["early_paper"]),
        str(b),
        f"{float(r['table1_test']):.0%}",
    ]


def _header(name: str) -> tuple[str, ...]:
    return (
        "open loop",
        "paper's",
        name,
        "of the bound",
        "paper's vs open (b / c, p)",
        f"{name} vs paper's (b / c, p)",
        f"torn (open / paper's / {name})",
        "paper's failures in the first second",
        "bound",
        "Table I test",
    )


def ensemble_markdown(rows: Sequence[Mapping[str, Any]]) -> str:
    """The Markdown table of the rows (successes with Wilson 95 % intervals)."""
    header = _header(str(rows[0]["improved_name"]))
    lines = ["| world | " + " | ".join(header) + " |", "|" + " --- |" * (len(header) + 1)]
    lines += [f"| {world_label(r)} | " + " | ".join(_cols(r)) + " |" for r in rows]
    return "\n".join(lines)


def ensemble_table(rows: Sequence[Mapping[str, Any]]) -> TextTable:
    """The report's table of the rows."""
    name = str(rows[0]["improved_name"])
    total = {k: sum(int(r[k]) for r in rows) for k in ("n", "open_loop", "paper", "improved")}
    bound = sum(int(r["bound"]["bound"]) for r in rows)
    kept = [s for s in (_split(r) for r in rows) if s is not None]
    return TextTable(
        f"The paper's controller and '{name}' on every world, on the same fruits",
        "World",
        _header(name),
        tuple((world_label(r), cells_of(*_cols(r))) for r in rows),
        notes=(
            "Successes with Wilson 95 % intervals; b / c the discordant pairs, p McNemar's "
            "exact test; 'of the bound' the improved controller's successes on the fruits "
            "the world's success bound (edgecut.sim.bound) counts savable, over the bound; "
            "beside it its successes on fruits the bound calls lost (the bound's slack).",
            f"In all: open loop {total['open_loop']}, the paper's {total['paper']}, "
            f"'{name}' {total['improved']} of {total['n']} fruits (bound {bound}"
            + (
                f"; {share_text(sum(s[0] for s in kept), sum(s[1] for s in kept), bound)} of it)."
                if len(kept) == len(rows)
                else ")."
            ),
        ),
    )


def plot_ensemble(rows: Sequence[Mapping[str, Any]]) -> Figure:
    """Successes per world (Wilson 95 % intervals) of the three controllers, and the bound."""
    if not rows:
        raise InvalidValueError("rows must hold at least one world; got none")
    fig = Figure(figsize=(max(6.0, 0.75 * len(rows) + 2.0), 3.8), layout="constrained")
    ax = fig.add_subplot()
    x = np.arange(len(rows), dtype=float)
    for k, (key, label) in enumerate(
        (
            ("open_loop", "open loop"),
            ("paper", "paper's"),
            ("improved", str(rows[0]["improved_name"])),
        )
    ):
        rates = np.array([r[key] / r["n"] for r in rows])
        ci = np.array([wilson_interval(int(r[key]), int(r["n"])) for r in rows])
        ax.errorbar(
            x + (k - 1) * 0.22, rates, yerr=[rates - ci[:, 0], ci[:, 1] - rates],
            fmt="o", capsize=3, label=label,
        )  # fmt: skip
    bound = [r["bound"]["bound"] / r["n"] for r in rows]
    ax.scatter(x, bound, marker="_", s=400, c="k", label="success bound")
    ax.set_xticks(x, [str(r["world"]).replace("harder_", "h:") for r in rows], rotation=30)
    ax.set_ylabel("success rate")
    ax.set_ylim(0.0, 1.0)
    ax.legend(loc="lower right", ncols=4, fontsize=8)
    ax.grid(axis="y", alpha=0.3)
    if not all(math.isfinite(b) for b in bound):
        raise InvalidValueError("every row's bound must be finite")
    return fig
