"""Import of trials from a CSV file of joint positions and efforts."""

from __future__ import annotations

import csv
import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from edgecut.robot.pr2 import PR2_JOINT_NAMES
from edgecut.store.errors import ImportFormatError
from edgecut.store.snapshots import _snapshots, equal_time_snapshot_ticks
from edgecut.trial import TrialRecord

__all__ = ["import_csv"]


def import_csv(
    path: str | os.PathLike[str], joint_names: Sequence[str] | None = None
) -> list[TrialRecord]:
    """Read trials from a CSV file of joint positions and efforts.

    Columns: ``t`` (s); the positions ``q0 .. q{n-1}`` and efforts ``effort0 ..
    effort{n-1}``, or, named, ``q_<joint>`` and ``effort_<joint>`` for each of
    ``joint_names`` (default the PR2 right arm's seven); optional ``dq0 ..`` /
    ``dq_<joint>``, ``label``, ``outcome`` and ``trial`` (rows with the same ``trial``
    value form one trial, in order of first appearance). ``t`` must increase within a
    trial. The 24-snapshot trace samples the efforts at 24 equally spaced times
    (:func:`equal_time_snapshot_ticks`); what a CSV lacks (targets, poses, belief) is NaN.

    Args:
        path: The CSV file (comma separated, one header row).
        joint_names: Joint names of the named form.

    Returns:
        The trials.

    Raises:
        ImportFormatError: If columns are missing (they are listed), a value is not a
            number, ``t`` does not increase, or ``label``/``outcome`` vary within a trial.
    """
    src = Path(path)
    try:
        with src.open(newline="", encoding="utf-8") as f:
            reader = csv.reader(f)
            header = [h.strip() for h in next(reader, [])]
            rows = [(line, row) for line, row in enumerate(reader, start=2) if row]
    except OSError as exc:
        raise ImportFormatError(f"cannot read CSV {str(src)!r}: {exc}") from None
    col = {h: j for j, h in enumerate(header)}
    if "q0" in col:
        nj = 0
        while f"q{nj}" in col:
            nj += 1
        q_cols = [f"q{j}" for j in range(nj)]
        e_cols = [f"effort{j}" for j in range(nj)]
        dq_cols = [f"dq{j}" for j in range(nj)]
    else:
        names = list(PR2_JOINT_NAMES if joint_names is None else joint_names)
        q_cols = [f"q_{j}" for j in names]
        e_cols = [f"effort_{j}" for j in names]
        dq_cols = [f"dq_{j}" for j in names]
    missing = [c for c in ["t", *q_cols, *e_cols] if c not in col]
    if missing:
        raise ImportFormatError(
            f"CSV {str(src)!r} lacks columns {missing} (it has {header}); expected t, "
            "q0..q6 and effort0..effort6, or q_<joint> and effort_<joint>"
        )
    has_dq = all(c in col for c in dq_cols)
    groups: dict[str, list[tuple[int, list[str]]]] = {}
    for line, row in rows:
        key = row[col["trial"]].strip() if "trial" in col and col["trial"] < len(row) else ""
        groups.setdefault(key, []).append((line, row))

    def number(line: int, row: list[str], name: str) -> float:
        j = col[name]
        try:
            return float(row[j])
        except (IndexError, ValueError):
            cell = row[j] if j < len(row) else "<missing>"
            raise ImportFormatError(
                f"CSV {str(src)!r}, line {line}, column {name!r}: {cell!r} is not a number"
            ) from None

    def constant(group: list[tuple[int, list[str]]], name: str, default: str) -> str:
        if name not in col:
            return default
        values = {row[col[name]].strip() for _, row in group if col[name] < len(row)}
        if len(values) > 1:
            raise ImportFormatError(
                f"CSV {str(src)!r}: column {name!r} must be constant within a trial; got "
                f"{sorted(values)}"
            )
        return values.pop() if values else default

    out = []
    for key, group in groups.items():
        t = np.array([number(line, row, "t") for line, row in group])
        bad = np.flatnonzero(np.diff(t) <= 0)
        if len(bad):
            raise ImportFormatError(
                f"CSV {str(src)!r}, line {group[bad[0] + 1][0]}: t must increase within a "
                f"trial{f' ({key!r})' if key else ''}; got {t[bad[0]]} then {t[bad[0] + 1]}"
            )
        q = np.array([[number(ln, r, c) for c in q_cols] for ln, r in group])
        effort = np.array([[number(ln, r, c) for c in e_cols] for ln, r in group])
        dq = (
            np.array([[number(ln, r, c) for c in dq_cols] for ln, r in group])
            if has_dq
            else np.full_like(q, np.nan)
        )
        n, nj = q.shape
        ticks = equal_time_snapshot_ticks(t)
        out.append(
            TrialRecord(
                seed=-1,
                mode="recorded",
                controller="recorded",
                t=t,
                q=q,
                dq=dq,
                effort=effort,
                q_target=np.full((n, nj), np.nan),
                nominal=np.full((n, 7), np.nan),
                commanded=np.full((n, 7), np.nan),
                tool=np.full((n, 7), np.nan),
                offset=np.full((n, 3), np.nan),
                belief=np.full(n, np.nan),
                snapshot_ticks=ticks,
                snapshots=_snapshots(effort, ticks),
                outcome=constant(group, "outcome", "unknown"),
                outcome_time=float(t[-1]),
                reason=f"imported from {src.name}" + (f", trial {key}" if key else ""),
                label=constant(group, "label", ""),
            )
        )
    if not out:
        raise ImportFormatError(f"CSV {str(src)!r} has a header but no rows")
    return out
