"""The reproduction's report: the paper's results section rebuilt from a run's results.

:func:`write_report` turns the results of a reproduction (the ``results.json`` content the
pipeline writes) and its trial records into

* ``report.html``: one self-contained page (inline CSS, figures as base64 PNG, the GIF as
  a base64 ``<img>``, no external resource) that reads like the paper's sections IV-VI:
  the nominal DMP, the dataset (Fig. 4), the classifier (Table I, Fig. 5, calibration) and
  the closed loop (Table II, the corrected path against the true boundary, a rendering),
  with the paper's own numbers beside the simulation's;
* ``tables.md``: the same tables in Markdown (:func:`tables_markdown`);
* ``figures/<name>.png`` and ``figures/<name>.svg`` for every figure;
* ``render/still.png`` and ``render/trial.gif``: one closed-loop trial.

Beyond the paper, the tables carry Wilson 95 % intervals of every success rate, the
failures by mode and, for the paired protocol (the same trial seeds, so the same fruits,
under every controller), McNemar's exact test on the discordant pairs.

Figure functions (:func:`plot_paths`, :func:`plot_success_rates`) take the data they
need and return a :class:`matplotlib.figure.Figure` built with the object API (no pyplot),
as :mod:`edgecut.figures` does.

Example:
    >>> wilson_interval(36, 50)  # doctest: +ELLIPSIS
    (0.583..., 0.825...)
    >>> round(mcnemar_exact(10, 2), 4)
    0.0386
"""

from __future__ import annotations

import base64
import html
import json
import math
import time
import warnings
from collections import Counter
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from edgecut.exceptions import EdgecutError, InvalidValueError
from edgecut.medium import Confusion, MediumClassifier, Reliability, SnapshotDataset
from edgecut.robot.knife import PARING_KNIFE, Knife
from edgecut.stats import mcnemar_exact, wilson_interval

if TYPE_CHECKING:
    from rich.console import Console
    from rich.table import Table as RichTable

    from edgecut.config import Scenario
    from edgecut.sim.fruit import Fruit
    from edgecut.trial import TrialRecord

__all__ = [
    "PAPER",
    "FAILURE_MODES",
    "ReportFiles",
    "edge_of_poses",
    "mcnemar_exact",
    "plot_paths",
    "plot_success_rates",
    "print_tables",
    "tables_markdown",
    "wilson_interval",
    "write_report",
]

"""Standard normal quantile of a two-sided 95 % interval."""

FAILURE_MODES = ("stuck_in_peel", "segment_torn", "aborted")
"""Failure kinds of the simulator, in the order the tables list them."""

_MODE_NAMES = {
    "stuck_in_peel": "Stuck in peel",
    "segment_torn": "Segment torn",
    "aborted": "Aborted",
}

PAPER: dict[str, Any] = {
    "nominal": {"trials": 10, "success": 2, "failures": {"stuck_in_peel": 7, "segment_torn": 1}},
    "open_loop": {"trials": 111, "success": 55, "failures": {}},
    "closed_loop": {"trials": 50, "success": 36, "failures": {"stuck_in_peel": 14}},
    "table_i": {
        "validation": {"tp": 673, "fn": 431, "fp": 306, "tn": 750},
        "test": {"tp": 174, "fn": 66, "fp": 65, "tn": 199},
    },
    "table_i_printed": {
        "validation": {"sensitivity": "0.61", "specificity": "0.71", "misclassification": "34 %"},
        "test": {"sensitivity": "0.73", "specificity": "0.75", "misclassification": "26 %"},
    },
}
"""The paper's numbers (its text and Tables I and II; /work/shared/reference/README.md).

``table_i_printed`` holds the rates as the paper prints them: its test sensitivity
174 / 240 = 0.725 is printed 0.73. The paper's open-loop failure modes are not given; its
14 closed-loop failures "entered the peel at the start of the cut and propagated deeply
before the peel could be classified" (counted here as stuck in the peel).
"""

_PAPER_TITLE = (
    "Surfing on an uncertain edge: Precision cutting of soft tissue using torque-based "
    "medium classification"
)
_PAPER_AUTHORS = "Straižys, Burke and Ramamoorthy"

_TRUTH_COLORS = {0: "0.6", 1: "tab:green", 2: "tab:blue"}
"""Executed-path colours by medium code (air, pulp, peel), as the rendering's trail."""

_PEEL_SHADE = "#f4b6b6"


# ------------------------------------------------------------------------ statistics
# ------------------------------------------------------------------------ reading results
@dataclass(frozen=True)
class _Rate:
    """Successes of one group of trials."""

    trials: int
    success: int
    failures: dict[str, int] = field(default_factory=dict)

    @property
    def failed(self) -> int:
        return self.trials - self.success

    @property
    def rate(self) -> float:
        return self.success / self.trials if self.trials else math.nan

    @property
    def ci(self) -> tuple[float, float]:
        return wilson_interval(self.success, self.trials)


def _rate(d: Any) -> _Rate | None:
    """A rate from a results row (``trials``, ``success``, ``failures``), None if unusable."""
    if not isinstance(d, Mapping):
        return None
    try:
        trials, success = int(d["trials"]), int(d["success"])
    except (KeyError, TypeError, ValueError):
        return None
    if trials < 0 or not 0 <= success <= trials:
        return None
    failures: dict[str, int] = {}
    raw = d.get("failures")
    if isinstance(raw, Mapping):
        for key, value in raw.items():
            try:
                failures[str(key)] = int(value)
            except (TypeError, ValueError):
                continue
    return _Rate(trials, success, failures)


def _rate_of_records(records: Sequence[TrialRecord] | None) -> _Rate | None:
    if not records:
        return None
    outcomes = Counter(str(r.outcome) for r in records)
    success = outcomes.pop("success", 0)
    return _Rate(len(records), success, dict(outcomes))


def _stage(
    results: Mapping[str, Any], records: Mapping[str, Sequence[TrialRecord]], key: str
) -> _Rate | None:
    """The rate of a stage: from the results, else from the stage's records."""
    if key == "open_loop":
        return (
            _rate(results.get("open_loop"))
            or _rate(results.get("dataset"))
            or _rate_of_records(records.get("dataset"))
        )
    return _rate(results.get(key)) or _rate_of_records(records.get(key))


def _paper_rate(key: str) -> _Rate:
    return _rate(PAPER[key]) or _Rate(0, 0)


def _confusion(d: Any) -> Confusion | None:
    if not isinstance(d, Mapping):
        return None
    try:
        return Confusion(int(d["tp"]), int(d["fn"]), int(d["fp"]), int(d["tn"]))
    except (KeyError, TypeError, ValueError):
        return None


def _num(d: Any, *keys: str) -> float:
    """The first finite number among ``d[key]`` (NaN if none)."""
    if not isinstance(d, Mapping):
        return math.nan
    for key in keys:
        v = d.get(key)
        if isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v):
            return float(v)
    return math.nan


def _label(name: str) -> str:
    """Column name of a controller row."""
    names = {
        "open_loop": "Open-loop",
        "paper": "Closed-loop",
        "closed_loop": "Closed-loop",
        "improved": "Closed-loop (improved)",
    }
    return names.get(name, name.replace("_", " ").capitalize())


# ------------------------------------------------------------------------ formatting
def _pct(x: float, digits: int = 0) -> str:
    return "n/a" if not math.isfinite(x) else f"{100 * x:.{digits}f} %"


def _r2(x: float) -> str:
    return "n/a" if not math.isfinite(x) else f"{x:.2f}"


def _r3(x: float) -> str:
    return "n/a" if not math.isfinite(x) else f"{x:.3f}"


def _ci_text(ci: tuple[float, float]) -> str:
    return f"{100 * ci[0]:.0f}–{100 * ci[1]:.0f} %"


def _p_text(p: float) -> str:
    if not math.isfinite(p):
        return "n/a"
    return "< 0.001" if p < 0.001 else f"{p:.3f}"


def _seconds(s: float) -> str:
    if not math.isfinite(s):
        return "n/a"
    if s < 120:
        return f"{s:.1f} s"
    if s < 7200:
        return f"{s / 60:.1f} min"
    return f"{s / 3600:.2f} h"


# ------------------------------------------------------------------------ tables
@dataclass(frozen=True)
class _Cell:
    text: str
    span: int = 1


_Row = tuple[str, tuple[_Cell, ...]]


@dataclass(frozen=True)
class _Table:
    """A table that renders as Markdown, HTML and rich, with optional header groups."""

    title: str
    stub: str
    columns: tuple[str, ...]
    rows: tuple[_Row, ...]
    groups: tuple[tuple[str, int], ...] = ()
    notes: tuple[str, ...] = ()

    def _header_names(self) -> list[str]:
        if not self.groups:
            return list(self.columns)
        names: list[str] = []
        i = 0
        for group, span in self.groups:
            names.extend(f"{group}: {c}" for c in self.columns[i : i + span])
            i += span
        return names + list(self.columns[i:])

    def _flat(self, cells: tuple[_Cell, ...]) -> list[str]:
        out: list[str] = []
        for c in cells:
            out.append(c.text)
            out.extend([""] * (c.span - 1))
        return out

    def markdown(self) -> str:
        """The table in Markdown (a bold title line, the table, italic notes)."""

        def line(cells: Sequence[str]) -> str:
            return "|" + "|".join(f" {c} " if c else " " for c in cells) + "|"

        lines = [f"**{self.title}**", ""]
        lines.append(line([self.stub, *self._header_names()]))
        lines.append("|---|" + "---:|" * len(self.columns))
        for name, cells in self.rows:
            lines.append(line([name, *self._flat(cells)]))
        for note in self.notes:
            lines += ["", f"*{note}*"]
        return "\n".join(lines)

    def html(self) -> str:
        """The table as an HTML ``<table>`` with caption, grouped headers and notes."""
        e = html.escape
        out = [
            '<div class="tbl"><table class="results">',
            f"<caption>{e(self.title)}</caption>",
            "<thead>",
        ]
        if self.groups:
            out.append("<tr><th></th>")
            used = 0
            for group, span in self.groups:
                out.append(f'<th colspan="{span}" class="group">{e(group)}</th>')
                used += span
            out.extend("<th></th>" for _ in self.columns[used:])
            out.append("</tr>")
        out.append(
            "<tr>"
            + f'<th class="stub">{e(self.stub)}</th>'
            + "".join(f"<th>{e(c)}</th>" for c in self.columns)
            + "</tr>"
        )
        out.append("</thead><tbody>")
        for name, cells in self.rows:
            tds = "".join(
                f'<td colspan="{c.span}">{e(c.text)}</td>'
                if c.span > 1
                else f"<td>{e(c.text)}</td>"
                for c in cells
            )
            out.append(f'<tr><th class="stub">{e(name)}</th>{tds}</tr>')
        out.append("</tbody></table>")
        for note in self.notes:
            out.append(f'<p class="note">{e(note)}</p>')
        out.append("</div>")
        return "\n".join(out)

    def rich(self) -> RichTable:
        """The table as a :class:`rich.table.Table`."""
        from rich.table import Table

        table = Table(title=self.title, title_justify="left", show_lines=False)
        table.add_column(self.stub, justify="left", style="bold")
        for name in self._header_names():
            table.add_column(name, justify="right")
        for name, cells in self.rows:
            table.add_row(name, *self._flat(cells))
        if self.notes:
            table.caption = " ".join(self.notes)
            table.caption_justify = "left"
        return table


def _cells(*texts: str) -> tuple[_Cell, ...]:
    return tuple(_Cell(t) for t in texts)


def _confusion_rows(
    blocks: Sequence[tuple[Confusion | None, Mapping[str, str] | None]],
) -> tuple[_Row, ...]:
    """Table I body: counts per block, then rates spanning each block's two columns."""

    def count(c: Confusion | None, attr: str) -> str:
        return "n/a" if c is None else str(getattr(c, attr))

    def rate(c: Confusion | None, printed: Mapping[str, str] | None, attr: str) -> _Cell:
        if printed is not None:
            return _Cell(printed[attr], 2)
        if c is None:
            return _Cell("n/a", 2)
        value = getattr(c, attr)
        return _Cell(_pct(value) if attr == "misclassification" else _r2(value), 2)

    peel = tuple(_Cell(count(c, a)) for c, _ in blocks for a in ("tp", "fn"))
    pulp = tuple(_Cell(count(c, a)) for c, _ in blocks for a in ("fp", "tn"))
    return (
        ("Actual Peel", peel),
        ("Actual Pulp", pulp),
        ("Sensitivity", tuple(rate(c, p, "sensitivity") for c, p in blocks)),
        ("Specificity", tuple(rate(c, p, "specificity") for c, p in blocks)),
        ("Misclas. rate", tuple(rate(c, p, "misclassification") for c, p in blocks)),
    )


def _table_one(results: Mapping[str, Any]) -> list[_Table]:
    clf = results.get("classifier")
    clf = clf if isinstance(clf, Mapping) else {}
    cols = ("Predicted Peel", "Predicted Pulp") * 2
    groups = (("Validation", 2), ("Test", 2))
    val, test = _confusion(clf.get("validation")), _confusion(clf.get("test"))
    notes = []
    setting = []
    if clf.get("feature_map") is not None:
        setting.append(f"feature map {clf['feature_map']}")
    c_value = _num(clf, "C")
    if math.isfinite(c_value):
        setting.append(f"C = {c_value:g}")
    notes.append(
        "Every snapshot is scored against its trial's outcome label, as in the paper; "
        "peel is the positive class." + (f" Classifier: {', '.join(setting)}." if setting else "")
    )
    if val is None and test is None:
        notes.append("No classifier evaluation in the results.")
    sim = _Table(
        "Table I. Logistic regression model evaluation (simulation)",
        "",
        cols,
        _confusion_rows([(val, None), (test, None)]),
        groups,
        tuple(notes),
    )
    pv = _confusion(PAPER["table_i"]["validation"])
    pt = _confusion(PAPER["table_i"]["test"])
    printed = PAPER["table_i_printed"]
    paper = _Table(
        "Table I. Logistic regression model evaluation (paper, real PR2)",
        "",
        cols,
        _confusion_rows([(pv, printed["validation"]), (pt, printed["test"])]),
        groups,
        ("111 real trials: 90 for training and 10-fold validation, 21 held out.",),
    )
    out = [sim, paper]
    # Beyond the paper: threshold-free scores, and the scores against the ground truth.
    blocks = [
        ("validation", "Validation (labels)"),
        ("test", "Test (labels)"),
        ("validation_truth", "Validation (truth)"),
        ("test_truth", "Test (truth)"),
    ]
    present = [(k, name) for k, name in blocks if isinstance(clf.get(k), Mapping)]
    if present:

        def row(label: str, fn: Callable[[Mapping[str, Any]], str]) -> _Row:
            return label, _cells(*(fn(clf[k]) for k, _ in present))

        def conf_rate(attr: str, fmt: Callable[[float], str]) -> Callable[[Any], str]:
            def get(d: Any) -> str:
                c = _confusion(d)
                value = _num(d, attr) if c is None else getattr(c, attr)
                return fmt(value)

            return get

        def samples(d: Any) -> str:
            c = _confusion(d)
            return "n/a" if c is None else str(c.n)

        rows = (
            row("Snapshots scored", samples),
            row("Sensitivity", conf_rate("sensitivity", _r2)),
            row("Specificity", conf_rate("specificity", _r2)),
            row("Misclas. rate", conf_rate("misclassification", _pct)),
            row("ROC AUC", lambda d: _r3(_num(d, "roc_auc", "auc"))),
            row("Brier score", lambda d: _r3(_num(d, "brier"))),
            row("ECE", lambda d: _r3(_num(d, "ece"))),
        )
        out.append(
            _Table(
                "Table I, beyond the paper: threshold-free scores",
                "",
                tuple(name for _, name in present),
                rows,
                notes=(
                    "Labels: every snapshot scored by its trial's outcome (the paper's "
                    "labelling). Truth: each snapshot scored by the medium at the blade when "
                    "it was taken (simulation only; snapshots in the air excluded). ECE: "
                    "expected calibration error over 10 equal-width bins.",
                ),
            )
        )
    return out


def _rate_rows(rates: Sequence[_Rate | None], modes: Sequence[str]) -> list[_Row]:
    def cell(r: _Rate | None, fn: Callable[[_Rate], str]) -> _Cell:
        return _Cell("n/a" if r is None else fn(r))

    def mode_count(mode: str) -> Callable[[_Rate], str]:
        def get(r: _Rate) -> str:
            if not r.failures and r.failed:
                return "—"
            return str(r.failures.get(mode, 0))

        return get

    rows: list[_Row] = [
        ("Successful trials", tuple(cell(r, lambda r: str(r.success)) for r in rates)),
        ("Failed trials", tuple(cell(r, lambda r: str(r.failed)) for r in rates)),
        ("Success rate", tuple(cell(r, lambda r: _pct(r.rate)) for r in rates)),
        ("Wilson 95 % interval", tuple(cell(r, lambda r: _ci_text(r.ci)) for r in rates)),
    ]
    for mode in modes:
        name = _MODE_NAMES.get(mode, mode.replace("_", " ").capitalize())
        rows.append((f"Failures: {name.lower()}", tuple(cell(r, mode_count(mode)) for r in rates)))
    return rows


def _modes(rates: Iterable[_Rate | None]) -> list[str]:
    seen = [m for r in rates if r is not None for m in r.failures]
    extra = sorted({m for m in seen if m not in FAILURE_MODES})
    return [*FAILURE_MODES, *extra]


def _mcnemar_of(entry: Any) -> tuple[int, int, float] | None:
    if not isinstance(entry, Mapping):
        return None
    try:
        b, c = int(entry["b"]), int(entry["c"])
    except (KeyError, TypeError, ValueError):
        return None
    p = _num(entry, "p")
    if not math.isfinite(p):
        p = mcnemar_exact(b, c)
    return b, c, p


def _table_two(
    results: Mapping[str, Any], records: Mapping[str, Sequence[TrialRecord]]
) -> list[_Table]:
    out = []
    nominal = _stage(results, records, "nominal")
    rates = [nominal, _paper_rate("nominal")]
    out.append(
        _Table(
            "Evaluation of the nominal DMP",
            "",
            ("Simulation", "Paper"),
            tuple(_rate_rows(rates, _modes(rates))),
            notes=("Paper: 10 trials on randomly chosen segments, section IV-B.",),
        )
    )
    open_loop = _stage(results, records, "open_loop")
    closed = _stage(results, records, "closed_loop")
    improved = results.get("improved")
    im_rate = _stage(results, records, "improved") if isinstance(improved, Mapping) else None
    rates = [open_loop, closed]
    columns = ["Open-loop", "Closed-loop"]
    notes = [
        "Open-loop: the dataset's trials of the nominal DMP; closed-loop: the "
        "nominal DMP corrected by the classifier's Pr(peel) (gain 0.01 m). Paper: "
        "111 open-loop and 50 closed-loop trials on real grapefruit (different "
        "fruits, so the comparison is unpaired); its open-loop failure modes are "
        "not reported ('—'), and all 14 closed-loop failures entered the peel at "
        "the start of the cut."
    ]
    if isinstance(improved, Mapping):
        name = str(improved.get("controller", "improved"))
        rates.append(im_rate)
        columns.append(f"Closed-loop ({name})")
        vs = _mcnemar_of(improved.get("vs_paper"))
        notes.append(
            f"{name}: {improved.get('description', '')}, on the same fresh fruits as the "
            "paper's controller"
            + (
                f" (discordant pairs {vs[0]} / {vs[1]}, McNemar exact p {_p_text(vs[2])})."
                if vs is not None
                else "."
            )
        )
    rates += [_paper_rate("open_loop"), _paper_rate("closed_loop")]
    columns += ["Open-loop (paper)", "Closed-loop (paper)"]
    out.append(
        _Table(
            "Table II. Method comparison",
            "Control scheme",
            tuple(columns),
            tuple(_rate_rows(rates, _modes(rates))),
            notes=tuple(notes),
        )
    )
    paired = results.get("paired")
    if isinstance(paired, Mapping) and isinstance(paired.get("rows"), Mapping):
        rows_d: Mapping[str, Any] = paired["rows"]
        names = sorted(rows_d, key=lambda k: (k != "open_loop", list(rows_d).index(k)))
        prates = [_rate(rows_d[k]) for k in names]
        table_rows = _rate_rows(prates, _modes(prates))
        tests = paired.get("mcnemar") if isinstance(paired.get("mcnemar"), Mapping) else {}
        assert isinstance(tests, Mapping)
        vs_open = [
            _mcnemar_of(tests.get(f"{k}_vs_open_loop")) if k != "open_loop" else None for k in names
        ]
        table_rows.append(
            (
                "Discordant pairs b / c",
                tuple(_Cell("—" if m is None else f"{m[0]} / {m[1]}") for m in vs_open),
            )
        )
        table_rows.append(
            (
                "McNemar exact p vs open loop",
                tuple(_Cell("—" if m is None else _p_text(m[2])) for m in vs_open),
            )
        )
        n = paired.get("n")
        notes = [
            (f"{int(n)} seeds. " if isinstance(n, int | float) else "")
            + "b: pairs where open loop failed and the controller succeeded; c: the "
            "reverse. McNemar's exact test (two-sided binomial on b of b + c)."
        ]
        bound = paired.get("success_bound")
        if isinstance(bound, Mapping) and isinstance(bound.get("lost"), Mapping):
            lost = ", ".join(
                f"{int(v)} {k.replace('_', ' ')}" for k, v in bound["lost"].items() if v
            )
            notes.append(
                f"Success bound: at most {int(bound['bound'])} / {int(bound['fruits'])} of "
                "these fruits can succeed under any controller whose correction stays within "
                f"{1e3 * float(bound['gain']):.0f} mm of the nominal path (edgecut.sim.bound; "
                f"lost whatever the controller: {lost or 'none'})."
            )
        out.append(
            _Table(
                "Table II, paired: every controller on the same trial seeds (same fruits)",
                "Control scheme",
                tuple(_label(k) for k in names),
                tuple(table_rows),
                notes=tuple(notes),
            )
        )
        others = [
            (str(k), m)
            for k, v in tests.items()
            if not str(k).endswith("_vs_open_loop") and (m := _mcnemar_of(v)) is not None
        ]
        if others:
            out.append(
                _Table(
                    "Further paired comparisons (McNemar's exact test)",
                    "Comparison",
                    ("b", "c", "p"),
                    tuple(
                        (
                            k.replace("_vs_", " vs ").replace("_", " "),
                            _cells(str(b), str(c), _p_text(p)),
                        )
                        for k, (b, c, p) in others
                    ),
                    notes=("b: the second failed and the first succeeded; c: the reverse.",),
                )
            )
    return out


def _all_tables(
    results: Mapping[str, Any], records: Mapping[str, Sequence[TrialRecord]] | None = None
) -> tuple[list[_Table], list[_Table]]:
    """(Table I group, Table II group) of the results."""
    if not isinstance(results, Mapping):
        raise InvalidValueError(f"results must be a dict; got {type(results).__name__}")
    return _table_one(results), _table_two(results, records or {})


def tables_markdown(results: dict[str, Any]) -> str:
    """Table I and Table II in the paper's layout, with the paper's numbers beside them.

    Table I (classifier evaluation: confusion matrices of validation and test with
    sensitivity, specificity and misclassification rate), then the same for the paper and
    the threshold-free scores beyond it; the nominal DMP's evaluation; Table II (rows
    Successful trials / Failed trials / Success rate, columns Open-loop / Closed-loop and
    the paper's), with Wilson 95 % intervals and failures by mode; with ``results["paired"]``
    the paired table (every controller row) with McNemar's exact p against open loop.

    Args:
        results: The ``results.json`` content; missing optional keys give ``n/a`` cells.

    Returns:
        Markdown text.
    """
    one, two = _all_tables(results)
    parts = ["## Classifier evaluation", *(t.markdown() for t in one)]
    parts += ["## Method comparison", *(t.markdown() for t in two)]
    return "\n\n".join(parts) + "\n"


def print_tables(results: dict[str, Any], console: Console | None = None) -> None:
    """Print Table I and Table II (and the extra tables) in the terminal with rich.

    Args:
        results: The ``results.json`` content.
        console: Where to print; default a new :class:`rich.console.Console`.
    """
    from rich.console import Console

    one, two = _all_tables(results)
    console = Console() if console is None else console
    for table in (*one, *two):
        console.print(table.rich())
        console.print()


# ------------------------------------------------------------------------ figures
def _quat_matrices(q: np.ndarray) -> np.ndarray:
    """(N, 3, 3) rotation matrices of (N, 4) quaternions (w, x, y, z), normalised first."""
    q = q / np.linalg.norm(q, axis=1, keepdims=True)
    w, x, y, z = q.T
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
            np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
            np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
        ],
        axis=1,
    )


def edge_of_poses(poses: npt.ArrayLike, knife: Knife = PARING_KNIFE) -> np.ndarray:
    """The edge's middle (N, 3) [m] for tool poses (N, 7) ``[x, y, z, qw, qx, qy, qz]``.

    ``edge = p + R(q) @ knife.edge_mid_in_tool``.
    """
    a = np.atleast_2d(np.asarray(poses, dtype=np.float64))
    if a.ndim != 2 or a.shape[1] != 7:
        raise InvalidValueError(f"poses must have shape (N, 7); got shape {a.shape}")
    return a[:, :3] + _quat_matrices(a[:, 3:]) @ knife.edge_mid_in_tool


def _section(fruit: Fruit, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Mid-plane coordinates [mm]: rho along ``fruit.radial`` from the axis, z from the face."""
    rel = np.asarray(points, dtype=np.float64) - fruit.center
    return 1e3 * (rel @ fruit.radial), 1e3 * rel[:, 2]


def plot_paths(
    record: TrialRecord,
    fruit: Fruit,
    *,
    knife: Knife = PARING_KNIFE,
    figsize: tuple[float, float] = (11.0, 5.2),
) -> Figure:
    """Nominal, commanded and executed edge paths against the true pulp/peel boundary.

    Left: the section through the scooped segment's mid-plane, in millimetres from the
    centre of the cut face: ``rho = (p - c)·u`` (horizontal, toward the segment's rim,
    ``u = fruit.radial``) and ``z`` (up). The outer skin (radius R), the pulp/peel
    boundary ``fruit.boundary_radius`` along the mid-plane directions, the nominal edge
    path (the DMP's poses), the commanded one (nominal plus the correction) and the
    executed one (``record.truth["edge"]``, else the measured tool poses), coloured by the
    medium at the blade; dots at the 24 snapshots, every sixth numbered.
    Right, top: Pr(peel) used by the controller and the correction's size [mm] over time,
    the background shaded where the blade was truly in the peel. Right, bottom: the edge's
    depth past the boundary [mm] (+ into the peel, − inside the pulp) with the fruit's
    hold depth (stuck) and tear margin (torn).

    Args:
        record: One trial (closed loop, for the corrections to show).
        fruit: The trial's fruit (``CuttingEnv(scenario).reset(seed=record.seed)``, then
            ``env.fruit``).
        knife: The knife the poses hold.
        figsize: Figure size [in].

    Returns:
        The figure, with four axes (section, belief, its twin, depth).
    """
    n = record.n_ticks
    if n == 0:
        raise InvalidValueError("record has no ticks to plot")
    t = np.asarray(record.t, dtype=np.float64)
    truth = record.truth or {}
    nominal = edge_of_poses(record.nominal, knife)
    commanded = edge_of_poses(record.commanded, knife)
    executed = (
        np.asarray(truth["edge"], dtype=np.float64)
        if "edge" in truth
        else edge_of_poses(record.tool, knife)
    )
    fig = Figure(figsize=figsize, layout="constrained")
    gs = fig.add_gridspec(2, 2, width_ratios=(1.15, 1.0))
    ax = fig.add_subplot(gs[:, 0])
    ax_b = fig.add_subplot(gs[0, 1])
    ax_d = fig.add_subplot(gs[1, 1], sharex=ax_b)

    # The section: skin, peel, pulp.
    from edgecut.sim.render import COLORS

    beta = np.linspace(0.0, math.pi, 361)
    u, ez = fruit.radial, np.array([0.0, 0.0, 1.0])
    dirs = np.cos(beta)[:, None] * u - np.sin(beta)[:, None] * ez
    rb = fruit.boundary_radius(dirs)
    r_mm = 1e3 * fruit.radius
    skin_x, skin_z = r_mm * np.cos(beta), -r_mm * np.sin(beta)
    bx, bz = 1e3 * rb * np.cos(beta), -1e3 * rb * np.sin(beta)
    ax.fill(skin_x, skin_z, color=COLORS["albedo"][:3], lw=0, zorder=0)
    ax.fill(bx, bz, color=COLORS["pulp"][:3], alpha=0.35, lw=0, zorder=1)
    ax.plot(skin_x, skin_z, color=COLORS["flavedo"][:3], lw=2.5, label="outer skin", zorder=2)
    ax.plot(bx, bz, color="darkred", lw=1.5, label="true pulp/peel boundary", zorder=2)
    ax.axhline(0.0, color="0.3", lw=0.8, zorder=2)

    nx, nz = _section(fruit, nominal)
    cx, cz = _section(fruit, commanded)
    ex, ez_ = _section(fruit, executed)
    ax.plot(nx, nz, color="0.25", ls="--", lw=1.3, label="nominal path (DMP)", zorder=3)
    ax.plot(cx, cz, color="tab:purple", ls=":", lw=1.6, label="commanded path", zorder=3)
    medium = np.asarray(truth.get("medium", np.zeros(n)), dtype=np.int64)
    segs = np.stack([np.column_stack([ex[:-1], ez_[:-1]]), np.column_stack([ex[1:], ez_[1:]])], 1)
    seg_colors = [_TRUTH_COLORS.get(int(m), "0.6") for m in medium[1:]]
    ax.add_collection(LineCollection(list(segs), colors=seg_colors, linewidths=2.4, zorder=4))
    ticks = np.asarray(record.snapshot_ticks, dtype=np.int64)
    ok = (ticks >= 0) & (ticks < n)
    ax.scatter(ex[ticks[ok]], ez_[ticks[ok]], s=12, color="black", zorder=5)
    for k in np.flatnonzero(ok).tolist():
        if k % 6 == 0 or k == len(ticks) - 1:
            ax.annotate(
                str(k),
                (ex[ticks[k]], ez_[ticks[k]]),
                textcoords="offset points",
                xytext=(4, 3),
                fontsize=7,
                zorder=6,
            )
    if not record.success:
        ax.scatter([ex[-1]], [ez_[-1]], marker="x", s=60, color="black", zorder=6)
    allx = np.concatenate([nx, cx, ex])
    allz = np.concatenate([nz, cz, ez_])
    ax.set_xlim(min(-0.1 * r_mm, float(allx.min()) - 3.0), 1.08 * r_mm)
    ax.set_ylim(-1.08 * r_mm, max(0.12 * r_mm, float(allz.max()) + 3.0))
    ax.set_aspect("equal")
    ax.set_xlabel("rho: distance from the fruit's axis toward the segment's rim [mm]")
    ax.set_ylabel("z: height above the cut face [mm]")
    handles = ax.get_legend_handles_labels()[0]
    handles += [
        Line2D([], [], color=_TRUTH_COLORS[1], lw=2.4, label="executed edge, in pulp"),
        Line2D([], [], color=_TRUTH_COLORS[2], lw=2.4, label="executed edge, in peel"),
        Line2D([], [], color=_TRUTH_COLORS[0], lw=2.4, label="executed edge, in air"),
    ]
    ax.legend(
        handles=handles,
        loc="upper center",
        bbox_to_anchor=(0.5, -0.1),
        ncols=2,
        fontsize="x-small",
    )
    ax.set_title(f"Mid-plane section, trial seed {record.seed}: {record.outcome}", fontsize=10)

    # Belief and correction over time.
    peel = medium == 2
    if peel.any():
        ax_b.fill_between(
            t,
            0,
            1,
            where=peel,
            transform=ax_b.get_xaxis_transform(),
            color=_PEEL_SHADE,
            lw=0,
            step="post",
            label="truth: blade in peel",
        )
    belief = np.asarray(record.belief, dtype=np.float64)
    ax_b.plot(t, belief, color="black", lw=1.3, drawstyle="steps-post", label="Pr(peel) used")
    ax_b.axhline(0.5, color="0.5", lw=0.7, ls=":")
    ax_b.set_ylim(0.0, 1.0)
    ax_b.set_ylabel("Pr(peel)")
    twin = ax_b.twinx()
    offset_mm = 1e3 * np.linalg.norm(np.asarray(record.offset, dtype=np.float64), axis=1)
    twin.plot(t, offset_mm, color="tab:purple", lw=1.2, ls="--", label="|correction|")
    twin.set_ylabel("|correction| [mm]")
    twin.set_ylim(0.0, max(10.5, float(np.nanmax(offset_mm)) * 1.05 if n else 10.5))
    h1, l1 = ax_b.get_legend_handles_labels()
    h2, l2 = twin.get_legend_handles_labels()
    ax_b.legend(h1 + h2, l1 + l2, loc="upper left", fontsize="x-small")
    if np.all(np.isnan(belief)):
        ax_b.text(0.5, 0.5, "open loop: no belief", transform=ax_b.transAxes, ha="center")
    ax_b.set_title("Belief and correction", fontsize=10)

    # Depth past the boundary.
    if "peel_depth" in truth and "pulp_margin" in truth:
        pd = 1e3 * np.asarray(truth["peel_depth"], dtype=np.float64)
        pm = 1e3 * np.asarray(truth["pulp_margin"], dtype=np.float64)
        depth = np.where(pd > 0, pd, -pm)
        depth = np.where(medium == 0, np.nan, depth)
        ax_d.plot(t, depth, color="black", lw=1.2)
        ax_d.axhline(
            1e3 * fruit.hold_depth,
            color=_TRUTH_COLORS[2],
            ls="--",
            lw=0.9,
            label=f"hold depth {1e3 * fruit.hold_depth:.1f} mm (stuck)",
        )
        ax_d.axhline(
            -1e3 * fruit.tear_margin,
            color=_TRUTH_COLORS[1],
            ls="--",
            lw=0.9,
            label=f"tear margin {1e3 * fruit.tear_margin:.1f} mm (torn)",
        )
        ax_d.axhline(0.0, color="darkred", lw=0.8)
        ax_d.legend(loc="lower left", fontsize="x-small")
    else:
        ax_d.text(0.5, 0.5, "no ground truth", transform=ax_d.transAxes, ha="center")
    ax_d.set_ylabel("depth past boundary [mm]\n(+ peel, − pulp)")
    ax_d.set_xlabel("time [s]")
    ax_d.grid(alpha=0.3)
    fig.suptitle("Nominal against corrected path and the true boundary")
    return fig


def plot_success_rates(
    rows: Mapping[str, tuple[int, int]],
    paper: Mapping[str, tuple[int, int]] | None = None,
    *,
    figsize: tuple[float, float] | None = None,
) -> Figure:
    """Success rates with Wilson 95 % intervals, the paper's beside them.

    Args:
        rows: Group name to ``(successes, trials)``, in display order (top to bottom).
        paper: Group name to the paper's ``(successes, trials)`` for the groups it has.
        figsize: Figure size [in].

    Returns:
        The figure, with one axis of horizontal bars.
    """
    if not rows:
        raise InvalidValueError("rows must hold at least one group; got none")
    names = list(rows)
    fig = Figure(figsize=figsize or (7.5, 0.55 * len(names) + 1.6), layout="constrained")
    ax = fig.add_subplot()
    y = np.arange(len(names))[::-1].astype(float)
    paper = paper or {}
    for yi, name in zip(y, names, strict=True):
        k, n = rows[name]
        rate = k / n if n else math.nan
        lo, hi = wilson_interval(k, n)
        ax.barh(yi, rate, height=0.6, color="tab:blue", alpha=0.8)
        ax.errorbar(rate, yi, xerr=[[rate - lo], [hi - rate]], color="black", capsize=4, lw=1)
        ax.text(min(hi, 1.0) + 0.015, yi, f"{k}/{n}", va="center", fontsize=8)
        if name in paper:
            pk, pn = paper[name]
            prate = pk / pn
            plo, phi = wilson_interval(pk, pn)
            ax.errorbar(
                prate,
                yi - 0.33,
                xerr=[[prate - plo], [phi - prate]],
                fmt="D",
                color="tab:red",
                ms=5,
                capsize=3,
                lw=1,
            )
    ax.set_yticks(y, names)
    ax.set_xlim(0.0, 1.12)
    ax.set_xlabel("success rate")
    ax.grid(axis="x", alpha=0.3)
    handles = [
        Patch(color="tab:blue", alpha=0.8, label="simulation (Wilson 95 % interval)"),
        Line2D([], [], color="tab:red", marker="D", ls="", label="paper (Wilson 95 % interval)"),
    ]
    if not paper:
        handles = handles[:1]
    fig.legend(handles=handles, loc="outside lower center", ncols=2, fontsize="small")
    ax.set_title("Success rates")
    return fig


# ------------------------------------------------------------------------ the report
@dataclass(frozen=True)
class ReportFiles:
    """What :func:`write_report` wrote.

    Attributes:
        html: The self-contained report page.
        tables_md: The tables in Markdown.
        figures: Figure name to its ``(png, svg)`` files.
        still: The rendered still of a closed-loop trial (None if not rendered).
        gif: The GIF replay of that trial (None if not rendered).
        notes: What was left out and why (also stated in the report).
    """

    html: Path
    tables_md: Path
    figures: dict[str, tuple[Path, Path]]
    still: Path | None = None
    gif: Path | None = None
    notes: tuple[str, ...] = ()


_CSS = """
body { font-family: Georgia, 'DejaVu Serif', serif; max-width: 1120px; margin: 2em auto;
       padding: 0 1.2em; color: #222; line-height: 1.45; background: #fff; }
h1 { font-size: 1.6em; margin-bottom: 0.2em; } h2 { border-bottom: 1px solid #ccc; }
.meta { color: #555; font-size: 0.92em; }
table.results { border-collapse: collapse; margin: 1em 0 0.3em 0; font-size: 0.92em; }
table.results caption { caption-side: top; text-align: left; font-weight: bold;
                        padding-bottom: 0.3em; }
table.results th, table.results td { border: 1px solid #bbb; padding: 0.25em 0.6em; }
table.results td { text-align: right; font-variant-numeric: tabular-nums; }
table.results th.stub { text-align: right; font-style: italic; font-weight: normal; }
table.results th.group { background: #eee; }
.side { display: flex; flex-wrap: wrap; gap: 2em; align-items: flex-start; }
.side .tbl { max-width: 34em; }
p.note { font-size: 0.85em; color: #555; max-width: 60em; margin: 0.2em 0 1em 0; }
figure { margin: 1.2em 0; } figure img { max-width: 100%; border: 1px solid #ddd; }
figcaption { font-size: 0.9em; color: #444; max-width: 60em; }
.missing { color: #8a4b00; font-style: italic; }
pre { background: #f6f6f6; padding: 0.8em; overflow-x: auto; font-size: 0.8em; }
"""


@dataclass(frozen=True)
class _Figure:
    """A figure of the page: its PNG and caption, or (no PNG) the note that replaces it."""

    png: bytes | None
    text: str


def _save(fig: Figure, folder: Path, name: str) -> tuple[Path, Path, bytes]:
    png, svg = folder / f"{name}.png", folder / f"{name}.svg"
    fig.savefig(png, dpi=110, metadata={"Software": None})
    fig.savefig(svg, format="svg", metadata={"Date": None})
    fig.clear()
    return png, svg, png.read_bytes()


def _img(data: bytes, mime: str, alt: str) -> str:
    b64 = base64.b64encode(data).decode("ascii")
    return f'<img src="data:{mime};base64,{b64}" alt="{html.escape(alt)}">'


def _figure_html(data: bytes, mime: str, number: int, caption: str) -> str:
    return (
        f"<figure>{_img(data, mime, f'Figure {number}')}"
        f"<figcaption><b>Figure {number}.</b> {html.escape(caption)}</figcaption></figure>"
    )


def _pick_failed(records: Sequence[TrialRecord]) -> TrialRecord | None:
    """The failed trial with the most snapshots taken (ties: the first)."""
    failed = [r for r in records if not r.success]
    if not failed:
        return None
    return max(failed, key=lambda r: int(np.sum(np.asarray(r.snapshot_ticks) >= 0)))


def _pick_closed_loop(records: Mapping[str, Sequence[TrialRecord]]) -> TrialRecord | None:
    """A closed-loop trial to show: a success with the largest correction, else the first."""
    recs = list(records.get("closed_loop") or [])
    if not recs:
        for key, value in records.items():
            if key.startswith("paired_") and key != "paired_open" and value:
                recs = list(value)
                break
    if not recs:
        return None

    def size(r: TrialRecord) -> float:
        off = np.asarray(r.offset, dtype=np.float64)
        return float(np.max(np.linalg.norm(off, axis=1))) if off.size else 0.0

    good = [r for r in recs if r.success]
    return max(good, key=size) if good else recs[0]


def _failure_timing(records: Sequence[TrialRecord]) -> str:
    """A sentence on when the closed-loop failures entered the peel (the paper's remark)."""
    failed = [r for r in records if not r.success]
    if not failed:
        return "None of the closed-loop trials failed."
    first_peel: list[int] = []
    for r in failed:
        medium = np.asarray((r.truth or {}).get("medium", []))
        ticks = np.asarray(r.snapshot_ticks, dtype=np.int64)
        hits = np.flatnonzero(medium == 2)
        if hits.size == 0:
            continue
        # Time index of the segment in which the blade first entered the peel.
        first_peel.append(int(np.searchsorted(ticks[ticks >= 0], hits[0])))
    modes = Counter(str(r.outcome) for r in failed)
    mode_text = ", ".join(f"{v} {_MODE_NAMES.get(k, k).lower()}" for k, v in modes.most_common())
    text = f"Of the {len(failed)} closed-loop failures ({mode_text})"
    if first_peel:
        early = sum(1 for k in first_peel if k < 6)
        text += (
            f", {len(first_peel)} had the blade in the peel at some point, {early} of them "
            f"first within the first quarter of the path (before snapshot 6; median first "
            f"peel contact at time index {float(np.median(first_peel)):.0f} of 24)"
        )
    return text + ". In the paper all 14 closed-loop failures entered the peel at the start."


def _scenario_of(
    results: Mapping[str, Any], scenario: Scenario | None, notes: list[str]
) -> Scenario | None:
    if scenario is not None:
        return scenario
    config = results.get("config")
    if isinstance(config, Mapping) and config:
        from edgecut.config import scenario_from_dict

        try:
            return scenario_from_dict(dict(config), source="results['config']")
        except Exception as exc:  # noqa: BLE001 - a report must not fail on a stale config
            notes.append(f"the scenario could not be rebuilt from results['config']: {exc}")
            return None
    notes.append("no scenario given: the boundary figure and the rendering are left out")
    return None


def write_report(
    results: dict[str, Any],
    records: dict[str, list[TrialRecord]],
    out: str | Path,
    *,
    classifier: MediumClassifier | None = None,
    dataset: SnapshotDataset | None = None,
    scenario: Scenario | None = None,
    render: bool = True,
) -> ReportFiles:
    """Write the report of a reproduction: HTML page, Markdown tables, figures, rendering.

    Args:
        results: The ``results.json`` content (see :func:`tables_markdown`); missing
            optional keys leave their parts out, saying so in the report.
        records: Trial records by stage: ``"nominal"``, ``"dataset"``, ``"closed_loop"``,
            and for the paired protocol ``"paired_open"``, ``"paired_closed"``, ...
        out: Output folder (created).
        classifier: The fitted classifier, for Fig. 5 and the reliability diagram.
        dataset: The snapshot dataset, for Fig. 4 and the reliability diagram (default:
            built from ``records["dataset"]``).
        scenario: The scenario the trials ran in, to rebuild a trial's fruit for the
            boundary figure and the rendering (default: from ``results["config"]``).
        render: Render a still and a GIF of one closed-loop trial; skipped, and noted in
            the report, when no OpenGL context can be made.

    Returns:
        The paths written. ``tables.md`` is :func:`tables_markdown` of the results, except
        that a stage row the results lack is counted from that stage's records.
    """
    start = time.perf_counter()
    if not isinstance(results, Mapping):
        raise InvalidValueError(f"results must be a dict; got {type(results).__name__}")
    if not isinstance(records, Mapping):
        raise InvalidValueError(f"records must be a dict of lists; got {type(records).__name__}")
    out = Path(out)
    fig_dir = out / "figures"
    fig_dir.mkdir(parents=True, exist_ok=True)
    notes: list[str] = []
    figures: dict[str, tuple[Path, Path]] = {}
    fig_html: dict[str, _Figure] = {}

    def add_figure(name: str, build: Callable[[], Figure], caption: str) -> None:
        try:
            fig = build()
            png, svg, data = _save(fig, fig_dir, name)
        except Exception as exc:  # noqa: BLE001 - one bad figure must not lose the report
            msg = f"figure '{name}' failed: {type(exc).__name__}: {exc}"
            warnings.warn(msg, RuntimeWarning, stacklevel=3)
            notes.append(msg)
            fig_html[name] = _Figure(None, f'<p class="missing">{html.escape(msg)}</p>')
            return
        figures[name] = (png, svg)
        fig_html[name] = _Figure(data, caption)

    def missing(key: str, name: str, why: str) -> None:
        notes.append(f"{name}: {why}")
        text = f"{html.escape(name)} left out: {html.escape(why)}."
        fig_html[key] = _Figure(None, f'<p class="missing">{text}</p>')

    # -------- Fig. 4: summary statistics.
    ds = dataset
    if ds is None and records.get("dataset"):
        try:
            ds = SnapshotDataset.from_records(records["dataset"])
        except EdgecutError as exc:
            notes.append(f"the dataset records do not make a snapshot dataset: {exc}")
    if ds is not None:
        from edgecut.figures import plot_summary_statistics

        n_pulp = int(np.sum(ds.labels == "pulp"))
        add_figure(
            "summary_statistics",
            lambda: plot_summary_statistics(ds),
            f"Summary statistics of the joint efforts over the 24 snapshots of "
            f"{ds.n_trials} open-loop trials ({n_pulp} pulp-labelled successes, "
            f"{ds.n_trials - n_pulp} peel-labelled failures): mean ± 1 std per joint "
            "(the paper's Fig. 4).",
        )
    else:
        missing("summary_statistics", "summary statistics (Fig. 4)", "no dataset given")

    # -------- Fig. 5: classified trace of a failed dataset trial.
    if classifier is None:
        missing("classified_trace", "classified trace (Fig. 5)", "no classifier given")
    else:
        from edgecut.figures import plot_classified_trace

        failed = _pick_failed(records.get("dataset") or [])
        snaps: np.ndarray | None = None
        truth_row: np.ndarray | None = None
        seed: int | None = None
        if failed is not None:
            snaps, seed = np.asarray(failed.snapshots), failed.seed
            try:
                single = SnapshotDataset.from_records([failed])
                truth_row = None if single.truth is None else np.asarray(single.truth[0])
            except EdgecutError:
                truth_row = None
        elif ds is not None and np.any(ds.labels == "peel"):
            idx = np.flatnonzero(ds.labels == "peel")
            i = int(idx[np.argmax(ds.present[idx].sum(axis=1))])
            snaps, seed = np.asarray(ds.snapshots[i]), int(ds.trial_ids[i])
            truth_row = None if ds.truth is None else np.asarray(ds.truth[i])
        if snaps is None:
            missing("classified_trace", "classified trace (Fig. 5)", "no failed dataset trial")
        else:
            s, tr = snaps, truth_row
            add_figure(
                "classified_trace",
                lambda: plot_classified_trace(classifier, s, truth=tr),
                f"Medium classification of a failed open-loop trial (seed {seed}) from its "
                "efforts: joints 1-3, the background red where Pr(peel) >= 0.5, Pr(peel) "
                "dashed; the strip on top is the simulator's ground truth (dark red peel, "
                "green pulp). The paper's Fig. 5.",
            )

    # -------- Reliability diagram.
    curves: dict[str, Reliability] = {}
    clf_res = results.get("classifier") if isinstance(results.get("classifier"), Mapping) else {}
    assert isinstance(clf_res, Mapping)
    for key, name in (("test", "test, trial labels"), ("test_truth", "test, ground truth")):
        rel = (
            clf_res.get(key, {}).get("reliability")
            if isinstance(clf_res.get(key), Mapping)
            else None
        )
        if isinstance(rel, Mapping):
            try:
                curves[name] = Reliability(
                    np.asarray(rel["edges"], dtype=np.float64),
                    np.asarray([np.nan if v is None else v for v in rel["mean_predicted"]]),
                    np.asarray([np.nan if v is None else v for v in rel["observed"]]),
                    np.asarray(rel["counts"], dtype=np.int64),
                )
            except (KeyError, TypeError, ValueError):
                pass
    if classifier is not None and ds is not None:
        from edgecut.medium import evaluate

        try:
            ev = evaluate(classifier, ds)
            if ev.label.reliability is not None:
                curves["all dataset trials, labels"] = ev.label.reliability
            if ev.truth is not None and ev.truth.reliability is not None:
                curves["all dataset trials, truth"] = ev.truth.reliability
        except Exception as exc:  # noqa: BLE001
            notes.append(f"evaluating the classifier on the dataset failed: {exc}")
    if curves:
        from edgecut.figures import plot_reliability

        add_figure(
            "reliability",
            lambda: plot_reliability(curves),
            "Reliability of Pr(peel): observed fraction of peel against the mean predicted "
            "probability per bin, and the samples per bin. 'Test' curves are on the held-out "
            "trials; 'all dataset trials' include the training trials (in-sample).",
        )
    else:
        missing(
            "reliability",
            "reliability diagram",
            "no classifier with a dataset, nor reliability data",
        )

    # -------- Success rates.
    bars: dict[str, tuple[int, int]] = {}
    paper_bars: dict[str, tuple[int, int]] = {}
    for key, name in (
        ("nominal", "nominal DMP"),
        ("open_loop", "open loop"),
        ("closed_loop", "closed loop"),
    ):
        r = _stage(results, records, key)
        if r is not None:
            bars[name] = (r.success, r.trials)
            p = _paper_rate(key)
            paper_bars[name] = (p.success, p.trials)
    paired = results.get("paired")
    if isinstance(paired, Mapping) and isinstance(paired.get("rows"), Mapping):
        for key, row in paired["rows"].items():
            r = _rate(row)
            if r is not None:
                label = f"paired: {_label(str(key)).lower()}"
                bars[label] = (r.success, r.trials)
                ref = {"open_loop": "open_loop", "paper": "closed_loop"}.get(str(key))
                if ref is not None:
                    p = _paper_rate(ref)
                    paper_bars[label] = (p.success, p.trials)
    if bars:
        add_figure(
            "success_rates",
            lambda: plot_success_rates(bars, paper_bars),
            "Success rates of every stage with Wilson 95 % intervals (blue), and the paper's "
            "(red diamonds, intervals from its counts: 2/10, 55/111, 36/50).",
        )
    else:
        missing("success_rates", "success rates", "no stage results")

    # -------- Paths against the boundary, and the rendering, of one closed-loop trial.
    shown = _pick_closed_loop(records)
    still: Path | None = None
    gif: Path | None = None
    render_html = ""
    if shown is None:
        missing("paths", "paths against the boundary", "no closed-loop trial records")
    else:
        scen = _scenario_of(results, scenario, notes)
        fruit = None
        knife = PARING_KNIFE
        if scen is not None:
            from edgecut.sim.env import CuttingEnv

            try:
                env = CuttingEnv(scen)
                env.reset(seed=shown.seed)
                fruit, knife = env.fruit, env.knife
            except Exception as exc:  # noqa: BLE001
                notes.append(f"rebuilding the fruit of trial seed {shown.seed} failed: {exc}")
            if shown.config_hash and shown.config_hash != scen.config_hash():
                notes.append(
                    f"trial seed {shown.seed} ran under config {shown.config_hash}, the fruit "
                    f"was rebuilt under {scen.config_hash()}: it may differ"
                )
        if fruit is None:
            missing("paths", "paths against the boundary", "the trial's fruit could not be rebuilt")
        else:
            f, kn, rec = fruit, knife, shown
            add_figure(
                "paths",
                lambda: plot_paths(rec, f, knife=kn),
                f"Closed-loop trial seed {rec.seed} ({rec.outcome}): the nominal edge path, "
                "the commanded one (nominal plus the correction) and the executed one, in the "
                "scooped segment's mid-plane against the true pulp/peel boundary and the "
                "outer skin; right, the belief and correction over time and the edge's depth "
                "past the boundary.",
            )
            if render:
                still, gif, render_html = _render(rec, f, kn, out / "render", notes)
            else:
                notes.append("rendering not requested")
                render_html = '<p class="missing">Rendering not requested.</p>'

    # -------- Tables and text.
    one, two = _all_tables(results, records)
    tables_md = out / "tables.md"
    md = ["## Classifier evaluation", *(t.markdown() for t in one)]
    md += ["## Method comparison", *(t.markdown() for t in two)]
    tables_md.write_text("\n\n".join(md) + "\n", encoding="utf-8")

    page = _page(results, records, scenario, one, two, fig_html, render_html, notes, start)
    html_path = out / "report.html"
    html_path.write_text(page, encoding="utf-8")
    return ReportFiles(html_path, tables_md, figures, still, gif, tuple(notes))


def _render(
    record: TrialRecord, fruit: Fruit, knife: Knife, folder: Path, notes: list[str]
) -> tuple[Path | None, Path | None, str]:
    """Still and GIF of one trial; (None, None, note) when no OpenGL context can be made."""
    from edgecut.sim.render import RenderingUnavailable, render_still, render_trial

    truth = record.truth or {}
    edge = truth.get("edge")
    if edge is not None and len(edge):
        deepest = int(np.argmin(np.asarray(edge)[:, 2]))
    else:
        deepest = record.n_ticks // 2
    try:
        still = render_still(
            fruit,
            record.q[deepest],
            folder / "still.png",
            knife=knife,
            trail=edge,
            trail_media=truth.get("medium"),
            text=f"seed {record.seed}: {record.outcome}",
        )
        gif = render_trial(fruit, record, folder / "trial.gif", knife=knife, fps=10.0)
    except RenderingUnavailable as exc:
        notes.append(f"rendering unavailable: {exc}")
        return (
            None,
            None,
            (
                f'<p class="missing">Rendering left out: no offscreen OpenGL context '
                f"({html.escape(str(exc))}).</p>"
            ),
        )
    except Exception as exc:  # noqa: BLE001 - a report must not fail on a picture
        msg = f"rendering failed: {type(exc).__name__}: {exc}"
        warnings.warn(msg, RuntimeWarning, stacklevel=2)
        notes.append(msg)
        return None, None, f'<p class="missing">{html.escape(msg)}</p>'
    caption = (
        f"Rendering of closed-loop trial seed {record.seed} ({record.outcome}), in the section "
        "through the scooped segment: pulp red, peel cream, the executed edge path green in "
        "the pulp, blue in the peel. Left: the knife at its deepest point with the whole "
        "path; right: the replay (GIF, 10 frames/s)."
    )
    body = (
        '<figure><div class="side">'
        + _img(still.read_bytes(), "image/png", "rendered still")
        + _img(gif.read_bytes(), "image/gif", "trial replay")
        + f"</div><figcaption>{html.escape(caption)}</figcaption></figure>"
    )
    return still, gif, body


def _para(text: str) -> str:
    return f"<p>{html.escape(text)}</p>"


def _rate_sentence(r: _Rate | None, what: str) -> str:
    if r is None:
        return f"No {what} results."
    lo, hi = r.ci
    return (
        f"{r.success} of {r.trials} {what} succeeded ({_pct(r.rate)}, Wilson 95 % interval "
        f"{100 * lo:.0f}–{100 * hi:.0f} %)"
    )


def _modes_sentence(r: _Rate | None) -> str:
    if r is None or not r.failures:
        return ""
    parts = [
        f"{v} {_MODE_NAMES.get(k, k.replace('_', ' ')).lower()}"
        for k, v in sorted(r.failures.items(), key=lambda kv: -kv[1])
        if v
    ]
    return f"; failures: {', '.join(parts)}" if parts else ""


def _page(
    results: Mapping[str, Any],
    records: Mapping[str, Sequence[TrialRecord]],
    scenario: Scenario | None,
    one: list[_Table],
    two: list[_Table],
    fig_html: Mapping[str, _Figure],
    render_html: str,
    notes: list[str],
    start: float,
) -> str:
    e = html.escape
    number = 0

    def figure(name: str) -> str:
        """The named figure, numbered in the order of the page."""
        nonlocal number
        entry = fig_html.get(name)
        if entry is None:
            return ""
        if entry.png is None:
            return entry.text
        number += 1
        return _figure_html(entry.png, "image/png", number, entry.text)

    config = results.get("config") if isinstance(results.get("config"), Mapping) else {}
    assert isinstance(config, Mapping)
    name = str(config.get("name") or (scenario.name if scenario is not None else "unknown"))
    from edgecut._version import __version__

    version = str(results.get("edgecut_version") or __version__)
    seed = results.get("seed", config.get("seed", "n/a"))
    wall = _num(results, "wall_s")
    config_hash = str(results.get("config_hash") or "n/a")

    nominal = _stage(results, records, "nominal")
    open_loop = _stage(results, records, "open_loop")
    closed = _stage(results, records, "closed_loop")
    head = []
    if closed is not None and open_loop is not None:
        head.append(
            f"In simulation the closed loop succeeded in {_pct(closed.rate)} of {closed.trials} "
            f"trials against {_pct(open_loop.rate)} of {open_loop.trials} open loop; the paper "
            "reports 72 % (36 of 50) against 50 % (55 of 111)."
        )
    body: list[str] = [
        "<!DOCTYPE html>",
        '<html lang="en"><head><meta charset="utf-8">',
        '<meta name="viewport" content="width=device-width, initial-scale=1">',
        f"<title>edgecut report: {e(name)}</title>",
        f"<style>{_CSS}</style></head><body>",
        "<h1>Surfing on an uncertain edge: a simulation reproduction</h1>",
        f'<p class="meta">Scenario <b>{e(name)}</b> · seed {e(str(seed))} · edgecut '
        f"{e(version)} · wall time {e(_seconds(wall))} · config {e(config_hash)}</p>",
        _para(
            f"This report reproduces the results of {_PAPER_AUTHORS}, “{_PAPER_TITLE}”, in "
            "simulation: a MuJoCo model of the PR2 right arm, holding a paring knife, scoops "
            "simulated half grapefruits whose pulp/peel boundary is irregular and unseen. The "
            "joint efforts come out of the arm's dynamics and its PID controller, the "
            "classifier sees only them, and the simulator's ground truth (the medium at the "
            "blade, its depth past the boundary) is used only to score. The paper's numbers, "
            "from 171 real trials, stand beside the simulation's; the simulated tissue's "
            "constants are calibration assumptions, so agreement in the rates is a check of "
            "the method's behaviour, not of the fruit."
        ),
    ]
    if head:
        body.append(_para(" ".join(head)))
    body.append(figure("success_rates"))

    # IV-B: the nominal DMP.
    body.append("<h2>Evaluation of the nominal DMP</h2>")
    body.append(
        _para(
            _rate_sentence(nominal, "nominal DMP trials")
            + _modes_sentence(nominal)
            + ". The paper: 2 of 10; 7 stuck in the peel, 1 torn segment."
        )
    )
    body.append(two[0].html())

    # V-A: the dataset.
    body.append("<h2>Learning the boundary region from joint efforts</h2>")
    body.append("<h3>Dataset</h3>")
    body.append(
        _para(
            _rate_sentence(open_loop, "open-loop dataset trials")
            + _modes_sentence(open_loop)
            + ". Each gives 24 snapshots of the 7 joint efforts, labelled by its outcome. "
            "The paper: 111 trials, 55 successes and 56 failures."
        )
    )
    body.append(figure("summary_statistics"))

    # V-B: classification.
    body.append("<h3>Classification</h3>")
    body.append(
        _para(
            "Logistic regression on the 7 efforts and the time index; the trials are split "
            "into training (10-fold cross-validation grouped by trial) and held-out test "
            "trials as in the paper (90 / 21 of 111)."
        )
    )
    body.append('<div class="side">' + one[0].html() + one[1].html() + "</div>")
    for t in one[2:]:
        body.append(t.html())
    body.append(figure("classified_trace"))
    body.append(figure("reliability"))

    # VI: online DMP adaptation.
    body.append("<h2>Online DMP adaptation</h2>")
    text = _rate_sentence(closed, "closed-loop trials") + _modes_sentence(closed) + "."
    if records.get("closed_loop"):
        text += " " + _failure_timing(records["closed_loop"])
    text += " The paper: 36 of 50 (72 %) against 50 % open loop."
    body.append(_para(text))
    for t in two[1:]:
        body.append(t.html())
    body.append(figure("paths"))
    body.append(render_html)

    # Beyond the paper: the improved controller on the same fruits.
    improved = results.get("improved")
    im_rate = _stage(results, records, "improved") if isinstance(improved, Mapping) else None
    if isinstance(improved, Mapping) and im_rate is not None:
        name_i = str(improved.get("controller", "improved"))
        vs = _mcnemar_of(improved.get("vs_paper"))
        text = (
            f"The controller '{name_i}' ({improved.get('description', '')})"
            " ran on the same fresh fruits as the paper's controller. "
            + _rate_sentence(im_rate, "trials")
            + _modes_sentence(im_rate)
            + "."
        )
        if vs is not None:
            text += (
                f" Against the paper's controller on the same fruits it won {vs[0]} pairs and "
                f"lost {vs[1]} (McNemar's exact p {_p_text(vs[2])})."
            )
        if records.get("improved"):
            text += " " + _failure_timing(records["improved"])
        body.append("<h2>Beyond the paper</h2>")
        body.append(_para(text))

    # The run.
    body.append("<h2>The run</h2>")
    stages = results.get("stages_s")
    if isinstance(stages, Mapping) and stages:
        rows = tuple(
            (str(k), _cells(_seconds(float(v))))
            for k, v in stages.items()
            if isinstance(v, int | float)
        )
        body.append(_Table("Time per stage", "Stage", ("Wall time",), rows).html())
    if notes:
        body.append("<p>Left out or noted:</p><ul>")
        body.extend(f"<li>{e(n)}</li>" for n in notes)
        body.append("</ul>")
    if config:
        text = json.dumps(config, indent=2, sort_keys=True, default=str)
        body.append(f"<details><summary>Resolved scenario</summary><pre>{e(text)}</pre></details>")
    body.append(
        f'<p class="meta">Report written in {time.perf_counter() - start:.1f} s by '
        f"edgecut.report.</p>"
    )
    body.append("</body></html>")
    return "\n".join(body) + "\n"
