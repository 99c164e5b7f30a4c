"""Every named controller on the same fruits: the ablation table of ``edgecut ablation``.

:func:`run_ablation` trains the classifier by the paper's protocol
(:func:`~edgecut.protocol.paper.reproduce` with the improved stage off, into
``out/protocol``), then runs open loop and each named controller of
:data:`edgecut.control.CONTROLLERS` on the same fresh fruits (the paired stage's seed: the
fruits ``edgecut reproduce --paired N`` runs), each into ``out/store/<name>``. Its table has
one row per controller: successes with a Wilson 95 % interval, failures by mode, and
McNemar's exact test against open loop and against the paper's controller. With
``residual`` it adds the row ``servo+residual``: the servo on a classifier trained by the
same protocol on the same trials with the residual feature map (efforts minus the
dataset's mean effort at each time index) instead of the paper's.

The table is written as ``ablation.json`` (:class:`AblationResult.table`) and
``ablation.md`` (:func:`ablation_markdown`) under ``out``.
"""

from __future__ import annotations

import functools
import json
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from edgecut._numerics import blas_info
from edgecut.campaign import TrialSpec, run_campaign
from edgecut.config import Scenario
from edgecut.control import (
    CONTROLLERS,
    ControllerSpec,
    controller_spec,
    make_controller,
    scenario_radial,
)
from edgecut.exceptions import InvalidValueError
from edgecut.medium import paper_protocol
from edgecut.protocol.bound import later_shares, shares
from edgecut.protocol.paper import (
    PAPER_SIZES,
    ProtocolSizes,
    paired_bound,
    reproduce,
    stage_seed,
)
from edgecut.protocol.summary import (
    clustered_records,
    mcnemar_paired,
    outcome_summary,
    segment_rates,
)
from edgecut.trial import TrialRecord

__all__ = ["RESIDUAL", "AblationResult", "ablation_markdown", "controller_factory", "run_ablation"]

RESIDUAL = "servo+residual"
"""The row of the servo on the residual feature map's classifier (``residual=True``)."""


@dataclass
class AblationResult:
    """What :func:`run_ablation` produced.

    Attributes:
        table: The content of ``ablation.json``: ``scenario``, ``seed``, ``trials``,
            ``classifier_test_misclassification`` (Table I's test figure), ``blas`` (the
            BLAS kernel the classifier was fitted with, :func:`edgecut._numerics.blas_info`)
            and ``rows``, one
            per controller (``open_loop`` first): :func:`~edgecut.protocol.outcome_summary`
            with ``vs_open_loop`` and ``vs_paper`` (McNemar's exact test, or ``None``).
        markdown: The content of ``ablation.md`` (:func:`ablation_markdown`).
        records: The trial records of each row.
        out: The output folder.
    """

    table: dict[str, Any]
    markdown: str
    records: dict[str, list[TrialRecord]]
    out: Path


def _test(m: Mapping[str, Any] | None) -> str:
    return "—" if m is None else f"{m['b']} / {m['c']}, p = {m['p']:.2g}"


def _row(name: str, s: Mapping[str, Any]) -> str:
    lo, hi = s["ci95"]
    f = s["failures"]
    return (
        f"| {name} | {s['success']} / {s['trials']} ({100 * s['success_rate']:.0f} %, "
        f"{100 * lo:.0f}-{100 * hi:.0f} %) | {f['stuck_in_peel']} | {f['segment_torn']} | "
        f"{f['aborted']} | {_test(s['vs_open_loop'])} | {_test(s['vs_paper'])} |"
    )


def ablation_markdown(table: Mapping[str, Any]) -> str:
    """The Markdown of an ablation table (``ablation.md`` without its final newline).

    Args:
        table: :attr:`AblationResult.table` (or ``ablation.json`` read back).

    Returns:
        A line naming the scenario, the seed and the fruits, then one table row per
        controller: successes (rate, Wilson 95 % interval), stuck, torn, aborted, and the
        discordant pairs ``b / c`` with McNemar's p against open loop and the paper's.
    """
    per_fruit = int(table.get("segments_per_fruit", 1))
    cut = f", {per_fruit} segments each" if per_fruit > 1 else ""
    lines = [
        f"Scenario `{table['scenario']}`, seed {table['seed']}, {table['trials']} paired "
        f"fruits{cut}.",
        "",
        "| controller | success (95 % CI) | stuck | torn | aborted | vs open loop b / c |"
        " vs paper b / c |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    lines += [_row(name, s) for name, s in table["rows"].items()]
    if per_fruit > 1:
        lines += ["", *_clustered_lines(table["rows"])]
    versus = table.get("versus")
    if versus:
        lines += ["", *_versus_lines(table["rows"], str(versus), per_fruit > 1)]
    if "success_bound" in table:
        lines += ["", *_bound_lines(table["success_bound"], per_fruit)]
    return "\n".join(lines)


def _versus_lines(rows: Mapping[str, Any], versus: str, clustered: bool) -> list[str]:
    """Each row against ``versus``: McNemar, and clustered over fruits in a fruit session."""
    head = f"| controller | vs {versus}: b / c, McNemar p |"
    rule = "| --- | --- |"
    if clustered:
        head += " clustered p, difference (95 % CI) |"
        rule += " --- |"
    lines = [f"Against `{versus}` on the same segments:", "", head, rule]
    for name, s in rows.items():
        m = s.get(f"vs_{versus}")
        if m is None:
            continue
        line = f"| {name} | {_test(m)} |"
        if clustered:
            c = s[f"vs_{versus}_clustered"]
            lo, hi = c["difference_ci"]
            line += (
                f" p = {c['p']:.2g}, {100 * c['difference']:+.1f} "
                f"({100 * lo:+.1f} to {100 * hi:+.1f}) pts |"
            )
        lines.append(line)
    return lines


def _share(s: Mapping[str, Any]) -> str:
    share = float(s["share"])
    pct = "—" if share != share else f"{100 * share:.1f} %"
    return f"{s['savable']} ({pct}, +{s['beyond']} beyond)"


def _bound_lines(bound: Mapping[str, Any], per_fruit: int) -> list[str]:
    """The success bound and each row's share of it (its successes on savable fruits)."""
    later = bound.get("later_shares")
    lines = [
        f"Success bound: {bound['bound']} of {bound['fruits']} segments savable by a path "
        f"within the gain (lost: "
        + ", ".join(f"{k} {v}" for k, v in bound["lost"].items() if v)
        + "). Share: successes on savable segments over the bound; '+k beyond': successes "
        "the bound calls lost.",
        "",
    ]
    if later:
        first = next(iter(later.values()))
        lines += [
            f"| controller | of the bound | segments 2-{per_fruit} (bound {first['bound']}) |",
            "| --- | --- | --- |",
        ]
        lines += [f"| {n} | {_share(s)} | {_share(later[n])} |" for n, s in bound["shares"].items()]
    else:
        lines += ["| controller | of the bound |", "| --- | --- |"]
        lines += [f"| {n} | {_share(s)} |" for n, s in bound["shares"].items()]
    return lines


def _clustered_lines(rows: Mapping[str, Any]) -> list[str]:
    """The clustered tests' lines: the trials share fruits, so McNemar's p above is too low."""
    lines = [
        "The trials are segments of shared fruits: McNemar's p above treats them as "
        "independent. Clustered over fruits (Durkalski et al. 2003; fruit-bootstrap 95 % "
        "interval of the difference in success rate):",
        "",
        "| controller | vs open loop: p, difference (95 % CI) |"
        " vs paper: p, difference (95 % CI) |",
        "| --- | --- | --- |",
    ]
    for name, s in rows.items():
        cells = []
        for key in ("vs_open_loop_clustered", "vs_paper_clustered"):
            c = s.get(key)
            if c is None:
                cells.append("—")
                continue
            lo, hi = c["difference_ci"]
            cells.append(
                f"p = {c['p']:.2g}, {100 * c['difference']:+.1f} "
                f"({100 * lo:+.1f} to {100 * hi:+.1f}) pts"
            )
        lines.append(f"| {name} | {cells[0]} | {cells[1]} |")
    return lines


def _names(controllers: Sequence[str] | None) -> list[str]:
    names = list(CONTROLLERS) if controllers is None else list(controllers)
    if not names:
        raise InvalidValueError("controllers must name at least one controller; got none")
    for name in names:
        if names.count(name) > 1:
            raise InvalidValueError(f"controllers lists {name!r} {names.count(name)} times")
        controller_spec(name)  # an unknown name is refused before any work
    return names


def controller_factory(
    name: str | ControllerSpec, classifier: dict[str, Any], scenario: Scenario
) -> Any:
    """A picklable factory of controller ``name`` (or a spec outside the registry).

    :func:`~edgecut.control.make_controller` with ``scenario``'s direction toward the
    centre, its control period and its fruit's centre, as every row of the ablation builds
    its controller.
    """
    return functools.partial(
        make_controller,
        name,
        classifier,
        (-scenario_radial(scenario)).tolist(),
        control_dt=scenario.physics.control_dt,
        center=list(scenario.fruit.center),
    )


def run_ablation(
    scenario: Scenario | None = None,
    *,
    out: str | Path = "out/ablation",
    trials: int = 300,
    controllers: Sequence[str] | None = None,
    residual: bool = False,
    seed: int | None = None,
    workers: int = 2,
    sizes: ProtocolSizes = PAPER_SIZES,
    resume: bool = False,
    log: Callable[[str], None] | None = None,
    bound: bool = False,
    versus: str | None = None,
) -> AblationResult:
    """Run open loop and every controller of ``controllers`` on the same ``trials`` fruits.

    Args:
        scenario: The scenario; ``None`` for ``configs/paper.toml``.
        out: Output folder: ``protocol/`` (the protocol's run), ``store/<name>`` (each
            row's trials), ``ablation.json`` and ``ablation.md``.
        trials: Paired fresh fruits (the trial seeds of ``reproduce --paired``).
        controllers: Names of :data:`~edgecut.control.CONTROLLERS`, in the table's order;
            ``None`` for all of them.
        residual: Add the row ``servo+residual`` (:data:`RESIDUAL`).
        seed: Campaign seed; ``None`` takes the scenario's.
        workers: Local worker processes.
        sizes: The protocol's trial counts, which train the classifier.
        resume: Reuse the trials already under ``out`` (same arguments only).
        log: Called with one line per stage and per row (``None``: silent).
        bound: Also compute the success bound on the paired fruits
            (:func:`~edgecut.protocol.paper.paired_bound`) and each row's share of it
            (one decimal; in a fruit session also over the segments after each fruit's
            first).
        versus: A row of ``controllers`` every other row is also tested against (McNemar,
            and clustered in a fruit session), e.g. ``"robust"``.

    Returns:
        The table, its Markdown and each row's records; ``ablation.json`` and
        ``ablation.md`` are written under ``out``.

    Raises:
        InvalidValueError: If ``trials`` is not an int >= 1, or ``controllers`` is empty
            or names a controller twice.
        UnknownNameError: If ``controllers`` names an unknown controller.
    """
    if isinstance(trials, bool) or not isinstance(trials, int) or trials < 1:
        raise InvalidValueError(f"trials must be an int >= 1; got {trials!r}")
    names = _names(controllers)
    if versus is not None and versus not in names:
        raise InvalidValueError(
            f"versus must be one of the controllers ({', '.join(names)}); got {versus!r}"
        )
    scenario = Scenario.default() if scenario is None else scenario
    seed = scenario.seed if seed is None else int(seed)
    say = log or (lambda _msg: None)
    out = Path(out)
    base = reproduce(
        scenario,
        out=out / "protocol",
        seed=seed,
        workers=workers,
        sizes=sizes,
        improved="none",
        resume=resume,
        progress=False,
        log=log,
    )
    classifier = base.classifier.to_dict()
    dmp = TrialSpec.from_scenario(scenario).dmp_dict
    p_seed = stage_seed(seed, "paired")

    per_fruit = scenario.fruit.segments_per_fruit  # trials counts fruits of K segments

    def campaign(name: str, spec: TrialSpec) -> list[TrialRecord]:
        return run_campaign(
            spec, trials * per_fruit, store=out / "store" / name, workers=workers,
            resume=resume, progress=False,
        )  # fmt: skip

    runs: dict[str, list[TrialRecord]] = {}
    runs["open_loop"] = campaign("open_loop", TrialSpec(scenario, dmp, None, seed=p_seed))
    rows = [(name, name, classifier) for name in names]
    if residual:
        res = paper_protocol(
            base.dataset,
            n_test=base.results["sizes"]["n_test"],
            n_folds=base.results["sizes"]["n_folds"],
            seed=seed,
            feature_map="residual",
        )
        rows.append((RESIDUAL, "servo", res.model.to_dict()))
    for row, name, model in rows:
        spec = TrialSpec(
            scenario,
            dmp,
            controller_factory(name, model, scenario),
            mode=controller_spec(name).mode,
            seed=p_seed,
            controller_name=row,
        )
        runs[row] = campaign(row, spec)
        say(f"{row}: {outcome_summary(runs[row])['success']} / {trials * per_fruit}")
    table = _table(scenario, seed, trials, base.results, runs, versus)
    if bound:
        say("the success bound on the paired fruits")
        b = paired_bound(TrialSpec(scenario, dmp, None, seed=p_seed), trials * per_fruit)
        b["shares"] = shares(b, runs)
        if per_fruit > 1:
            b["later_shares"] = later_shares(b, runs)
        for key in ("lost_seeds", "saved_seeds"):
            b.pop(key)
        table["success_bound"] = b
    markdown = ablation_markdown(table)
    out.mkdir(parents=True, exist_ok=True)
    (out / "ablation.json").write_text(json.dumps(table, indent=2) + "\n")
    (out / "ablation.md").write_text(markdown + "\n")
    return AblationResult(table, markdown, runs, out)


def _table(
    scenario: Scenario,
    seed: int,
    trials: int,
    results: Mapping[str, Any],
    runs: Mapping[str, list[TrialRecord]],
    versus: str | None = None,
) -> dict[str, Any]:
    """The content of ``ablation.json``."""
    rows: dict[str, Any] = {}
    per_fruit = scenario.fruit.segments_per_fruit
    for name, recs in runs.items():
        refs = {"vs_open_loop": None if name == "open_loop" else runs["open_loop"]}
        with_paper = "paper" in runs and name not in ("paper", "open_loop")
        refs["vs_paper"] = runs["paper"] if with_paper else None
        if versus is not None and versus != "paper":
            refs[f"vs_{versus}"] = None if name in ("open_loop", versus) else runs[versus]
        row = outcome_summary(recs)
        for key, ref in refs.items():
            row[key] = None if ref is None else mcnemar_paired(ref, recs)
            if per_fruit > 1:  # the trials share fruits: the clustered test beside
                row[f"{key}_clustered"] = None if ref is None else clustered_records(ref, recs)
        if per_fruit > 1:
            row["by_segment"] = segment_rates(recs)
        rows[name] = row
    session: dict[str, Any] = {"segments_per_fruit": per_fruit} if per_fruit > 1 else {}
    if versus is not None:
        session["versus"] = versus
    return {
        "scenario": scenario.name,
        "seed": seed,
        "trials": trials,
        **session,
        "classifier_test_misclassification": results["classifier"]["test"]["misclassification"],
        "blas": blas_info(),
        "rows": rows,
    }
