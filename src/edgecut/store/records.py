"""A trial record <-> the Arrow table of its data file, and the per-trial JSON metadata.

A data file is self-contained: its columns are the per-tick arrays and its Parquet
key-value metadata (:data:`TRIAL_META_KEY`) carries the per-trial fields as JSON.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa

from edgecut.exceptions import InvalidValueError, ShapeError
from edgecut.store.atomic import parquet_bytes
from edgecut.store.errors import CorruptTrialError, StoreError, StoreMismatchError
from edgecut.store.stats import STATS_META_KEY, Stats, episode_stats, stats_meta_bytes
from edgecut.trial import TrialRecord

__all__ = ["FORMAT_VERSION", "TRIAL_META_KEY"]

FORMAT_VERSION = 2
"""Version of the store's own metadata (``meta/edgecut.json`` and the per-trial JSON).

1: the LeRobot ``episode_index`` column was the trial index (and the per-trial JSON named
it ``episode_index``). 2: ``episode_index`` is the trial's position among the stored
trials (dense, as LeRobot looks episodes up by position), the trial index is the
``trial_index`` column and JSON field, and each file carries its episode's statistics.
Version 1 files still read; a writable store rewrites them as version 2 when it syncs.
"""
TRIAL_META_KEY = b"edgecut.trial"
"""Parquet key-value metadata key of a data file's per-trial JSON."""

# (TrialRecord attribute, data column); order is the column order of a data file.
_TICK_COLUMNS: tuple[tuple[str, str], ...] = (
    ("q", "observation.state"),
    ("dq", "observation.velocity"),
    ("effort", "observation.effort"),
    ("q_target", "action"),
    ("tool", "observation.tool_pose"),
    ("nominal", "nominal_pose"),
    ("commanded", "commanded_pose"),
    ("offset", "offset"),
    ("belief", "belief"),
)


def jsonable(value: Any) -> Any:
    """A JSON-safe copy: numpy to Python, NaN to None, ±inf to "Infinity" / "-Infinity"."""
    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return jsonable(value.tolist())
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        v = float(value)
        if math.isfinite(v):
            return v
        if math.isinf(v):
            return "Infinity" if v > 0 else "-Infinity"
        return None
    if value is None or isinstance(value, str):
        return value
    return str(value)


def float_from_json(value: Any) -> float:
    if value is None:
        return math.nan
    if isinstance(value, str):
        return {"Infinity": math.inf, "-Infinity": -math.inf}.get(value, math.nan)
    return float(value)


def snapshots_of(meta: Mapping[str, Any]) -> tuple[np.ndarray, np.ndarray]:
    """The (m,) snapshot ticks and (m, k) snapshots of a trial's JSON (``None`` is NaN)."""
    ticks = np.array([int(v) for v in meta["snapshot_ticks"]], dtype=np.int64)
    rows = meta["snapshots"]
    width = len(rows[0]) if rows else 0
    snaps = np.array([[float_from_json(v) for v in row] for row in rows], dtype=np.float64).reshape(
        len(rows), width
    )
    return ticks, snaps


_SESSION_FIELDS = ("fruit_index", "segment_index", "fruit_seed")
"""A fruit session's per-trial fields: written only when set (a fresh fruit per trial's
file is as it was before they existed)."""


def trial_meta(index: int, record: TrialRecord) -> dict[str, Any]:
    meta = {
        "format_version": FORMAT_VERSION,
        "trial_index": int(index),
        "seed": int(record.seed),
        "mode": str(record.mode),
        "controller": str(record.controller),
        "outcome": str(record.outcome),
        "outcome_time": jsonable(float(record.outcome_time)),
        "reason": str(record.reason),
        "label": str(record.label),
        "config_hash": str(record.config_hash),
        "snapshot_ticks": [int(v) for v in np.asarray(record.snapshot_ticks).ravel()],
        "snapshots": jsonable(np.asarray(record.snapshots, dtype=np.float64)),
        "truth": list(record.truth),
        "events": jsonable(list(record.events)),
    }
    for name in _SESSION_FIELDS:
        value = getattr(record, name)
        if value is not None:
            meta[name] = int(value)
    if record.memory is not None:  # a remembering controller's, after this segment
        meta["memory"] = jsonable(dict(record.memory))
    return meta


def check_joints(record: TrialRecord, index: int, root: Path, names: tuple[str, ...]) -> None:
    """Refuse a trial of another arm's joint count than the store's."""
    if (nj := np.shape(record.q)[-1]) != len(names):
        raise StoreMismatchError(
            f"trial {index} has {nj} joints; store {str(root)!r} holds {len(names)} "
            f"({', '.join(names)}): one arm per store"
        )


def check_record(record: TrialRecord, what: str) -> int:
    """Validate a record's shapes before anything is written; return its tick count."""
    if not isinstance(record, TrialRecord):
        raise InvalidValueError(f"{what} must be a TrialRecord; got {type(record).__name__}")
    t = np.asarray(record.t)
    if t.ndim != 1 or len(t) == 0:
        raise ShapeError(f"{what}.t must have shape (n,) with n >= 1; got shape {t.shape}")
    n = len(t)
    for attr, _ in _TICK_COLUMNS:
        a = np.asarray(getattr(record, attr))
        if a.shape[:1] != (n,) or a.ndim > 2 or (a.ndim == 2 and a.shape[1] == 0):
            raise ShapeError(
                f"{what}.{attr} must have shape ({n},) or ({n}, k), one row per tick; "
                f"got shape {a.shape}"
            )
    for key, arr in record.truth.items():
        a = np.asarray(arr)
        if a.shape[:1] != (n,) or a.ndim > 2:
            raise ShapeError(
                f"{what}.truth[{key!r}] must have shape ({n},) or ({n}, k); got shape {a.shape}"
            )
    ticks = np.asarray(record.snapshot_ticks)
    snaps = np.asarray(record.snapshots)
    if ticks.ndim != 1 or snaps.ndim != 2 or snaps.shape[0] != len(ticks):
        raise ShapeError(
            f"{what}.snapshots must have shape (m, k) and snapshot_ticks shape (m,); got "
            f"{snaps.shape} and {ticks.shape}"
        )
    return n


def _column(arr: np.ndarray) -> pa.Array:
    a = np.ascontiguousarray(arr)
    if a.ndim == 1:
        return pa.array(a)
    return pa.FixedSizeListArray.from_arrays(pa.array(a.reshape(-1)), a.shape[1])


def encode(
    index: int, record: TrialRecord, offset: int, position: int, reuse: Stats | None = None
) -> tuple[bytes, Stats]:
    """The Parquet bytes of one trial's data file, and its episode statistics.

    Args:
        index: The trial index.
        record: The trial.
        offset: The LeRobot ``index`` of its first frame.
        position: Its LeRobot ``episode_index``: its rank among the stored trials.
        reuse: The statistics of this trial's file as stored before (when only its
            position changes): all but those of ``episode_index`` and ``index`` are kept.
    """
    n = len(record.t)
    frames = np.arange(n, dtype=np.int64)
    arrays: dict[str, np.ndarray] = {
        "timestamp": np.asarray(record.t, dtype=np.float64),
        "frame_index": frames,
        "episode_index": np.full(n, position, dtype=np.int64),
        "index": frames + offset,
        "task_index": np.zeros(n, dtype=np.int64),
        "trial_index": np.full(n, index, dtype=np.int64),
    }
    for attr, name in _TICK_COLUMNS:
        arrays[name] = np.asarray(getattr(record, attr))
    for key, arr in record.truth.items():
        arrays[f"truth.{key}"] = np.asarray(arr)
    meta = json.dumps(trial_meta(index, record), allow_nan=False)
    stats = episode_stats(arrays, reuse)
    table = pa.table({name: _column(a) for name, a in arrays.items()})
    table = table.replace_schema_metadata(
        {TRIAL_META_KEY: meta.encode(), STATS_META_KEY: stats_meta_bytes(stats)}
    )
    return parquet_bytes(table), stats


def to_numpy(col: pa.ChunkedArray) -> np.ndarray:
    arr = col.combine_chunks()
    if pa.types.is_fixed_size_list(arr.type):
        width = arr.type.list_size
        flat = arr.flatten().to_numpy(zero_copy_only=False)
        return np.array(flat, copy=True).reshape(-1, width)
    return np.array(arr.to_numpy(zero_copy_only=False), copy=True)


def decode(table: pa.Table, path: Path) -> TrialRecord:
    """The record of a data file's table; CorruptTrialError if it is not a trial's."""
    meta = meta_of_schema(table.schema, path)

    def get(name: str) -> np.ndarray:
        if name not in table.column_names:
            raise CorruptTrialError(f"{str(path)!r} has no column {name!r}")
        arr = to_numpy(table.column(name))
        if arr.dtype.kind not in "fiub":
            kind = table.schema.field(name).type
            raise CorruptTrialError(f"{str(path)!r}: column {name!r} must hold numbers; got {kind}")
        return arr

    truth = {key: get(f"truth.{key}") for key in meta["truth"]}
    ticks, snaps = snapshots_of(meta)
    arrays: dict[str, Any] = {attr: get(name) for attr, name in _TICK_COLUMNS}
    record = TrialRecord(
        seed=int(meta["seed"]),
        mode=str(meta["mode"]),
        controller=str(meta["controller"]),
        t=get("timestamp"),
        snapshot_ticks=ticks,
        snapshots=snaps,
        outcome=str(meta["outcome"]),
        outcome_time=float_from_json(meta["outcome_time"]),
        reason=str(meta["reason"]),
        label=str(meta["label"]),
        truth=truth,
        events=list(meta["events"]),
        config_hash=str(meta["config_hash"]),
        **arrays,
    )
    for name in _SESSION_FIELDS:
        if name in meta:
            setattr(record, name, int(meta[name]))
    if "memory" in meta:
        record.memory = dict(meta["memory"])
    try:
        check_record(record, "the trial")
    except ShapeError as exc:
        raise CorruptTrialError(f"{str(path)!r}: {exc}") from None
    return record


def meta_of_schema(schema: pa.Schema, path: Path) -> dict[str, Any]:
    raw = (schema.metadata or {}).get(TRIAL_META_KEY)
    if raw is None:
        raise CorruptTrialError(
            f"{str(path)!r} is not an edgecut trial file: its Parquet metadata has no "
            f"{TRIAL_META_KEY.decode()!r} entry"
        )
    try:
        meta = json.loads(raw)
    except (ValueError, RecursionError) as exc:  # RecursionError: nested too deeply
        raise CorruptTrialError(f"{str(path)!r}: the trial metadata is not JSON ({exc})") from None
    version = meta.get("format_version") if isinstance(meta, dict) else None
    if not isinstance(version, int) or not 1 <= version <= FORMAT_VERSION:
        raise CorruptTrialError(
            f"{str(path)!r}: trial metadata format_version must be 1..{FORMAT_VERSION}; "
            f"got {version!r}"
        )
    _check_trial_meta(meta, path)
    return meta


_INT64 = range(-(2**63), 2**63)
_STRING_FIELDS = ("mode", "controller", "outcome", "reason", "label", "config_hash")
_TRIAL_FIELDS: tuple[str, ...] = ("seed", *_STRING_FIELDS, "outcome_time")
_TRIAL_FIELDS += ("snapshot_ticks", "snapshots", "truth", "events")


def index_field(meta: Mapping[str, Any]) -> str:
    """The per-trial JSON field holding the trial index: ``episode_index`` in version 1."""
    return "episode_index" if meta.get("format_version") == 1 else "trial_index"


def _is_int(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool) and value in _INT64


def _is_json_float(value: Any) -> bool:
    """What :func:`jsonable` writes for a float: a number, None (NaN) or ±"Infinity"."""
    return (
        value is None
        or value in ("Infinity", "-Infinity")
        or (isinstance(value, (int, float)) and not isinstance(value, bool) and _finite(value))
    )


def _finite(value: float) -> bool:
    try:
        return math.isfinite(value)
    except OverflowError:  # an int past float's range
        return False


def check_store_meta(meta: dict[str, Any], path: Path) -> None:
    """Refuse a ``meta/edgecut.json`` whose fields are of another type than the store writes."""
    names = meta.get("joint_names")
    for key, ok, expected in (
        ("config_hash", isinstance(meta.get("config_hash"), (str, type(None))), "a string or null"),
        ("campaign", isinstance(meta.get("campaign"), (dict, type(None))), "an object or null"),
        ("robot_type", isinstance(meta.get("robot_type", ""), str), "a string"),
        (
            "joint_names",
            isinstance(names, list) and all(isinstance(n, str) for n in names),
            "a list of joint names",
        ),
    ):
        if not ok:
            got = meta.get(key, "<missing>")
            raise StoreError(f"{str(path)!r}: {key} must be {expected}; got {got!r:.80}")


def _check_trial_meta(meta: dict[str, Any], path: Path) -> None:
    """Refuse a data file whose per-trial JSON lacks a field or has one of another type."""

    def bad(field: str, expected: str) -> CorruptTrialError:
        got = meta.get(field, "<missing>")
        return CorruptTrialError(
            f"{str(path)!r}: trial metadata field {field!r} must be {expected}; got {got!r:.80}"
        )

    for name in (index_field(meta), *_TRIAL_FIELDS):
        if name not in meta:
            raise bad(name, "present")
    for name in (index_field(meta), "seed"):
        if not _is_int(meta.get(name)):
            raise bad(name, "an int")
    for name in _SESSION_FIELDS:
        if name in meta and not (_is_int(meta[name]) and meta[name] >= 0):
            raise bad(name, "a non-negative int")
    if "memory" in meta and not isinstance(meta["memory"], dict):
        raise bad("memory", "a JSON object")
    for name in _STRING_FIELDS:
        if not isinstance(meta.get(name), str):
            raise bad(name, "a string")
    if not _is_json_float(meta.get("outcome_time")):
        raise bad("outcome_time", "a number, null or 'Infinity'")
    ticks, rows = meta.get("snapshot_ticks"), meta.get("snapshots")
    if not (isinstance(ticks, list) and all(_is_int(v) for v in ticks)):
        raise bad("snapshot_ticks", "a list of ints")
    if not (
        isinstance(rows, list)
        and len(rows) == len(ticks)
        and all(isinstance(r, list) and len(r) == len(rows[0]) for r in rows)
        and all(_is_json_float(v) for r in rows for v in r)
    ):
        raise bad("snapshots", f"{len(ticks)} rows (one per snapshot tick) of equal length")
    truth = meta.get("truth")
    if not (isinstance(truth, list) and all(isinstance(k, str) for k in truth)):
        raise bad("truth", "a list of column names")
    if not isinstance(meta.get("events"), list):
        raise bad("events", "a list")
