"""Crash-safe storage of trials: one Parquet file per trial, in the LeRobot v3 layout.

A :class:`TrialStore` is a directory::

    root/
      meta/edgecut.json                      store identity: config hash, campaign, joints
      meta/info.json                         LeRobot v3 dataset info (rewritten last)
      meta/tasks.parquet                     LeRobot v3 task table (one task)
      meta/episodes/chunk-000/file-000.parquet   one row per trial (episode)
      data/chunk-000/episode_000000.parquet  the per-tick frames of trial 0
      data/chunk-000/episode_000001.parquet  ...

Every file is written to a hidden temporary name in its own directory, flushed,
``os.fsync``-ed, then ``os.replace``-d into place and the directory fsynced: a file is
either absent or complete, never partly written. A trial's data file is self-contained
(the per-trial fields travel in its Parquet key-value metadata), so the store loads from
the data files alone; ``meta/episodes`` and ``meta/info.json`` are derived from them and
rewritten after each trial, ``info.json`` last.

The episode index is the trial's index in the campaign, given by the caller, so the store
does not depend on the order trials finish in. The LeRobot ``index`` column (the frame's
position in the whole dataset) is contiguous over the trials present, in episode order:
when a trial arrives before one of lower index, the data files after it are rewritten
(atomically, with the same bytes but for ``index``). Parquet writing is deterministic
(fixed zstd level, no timestamps, page checksums): the same trials give the same bytes.

See ``docs/store.md`` for the columns, the LeRobot v3 correspondence and the rosbag2 and
CSV formats of :func:`export_rosbag`, :func:`import_rosbag` and :func:`import_csv`.
"""

from __future__ import annotations

import contextlib
import csv
import json
import math
import os
import re
import shutil
import tempfile
import warnings
from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
import numpy.typing as npt
import pyarrow as pa
import pyarrow.parquet as pq

from edgecut.exceptions import EdgecutError, InvalidValueError, ShapeError
from edgecut.robot.pr2 import PR2_JOINT_NAMES
from edgecut.trial import N_SNAPSHOTS, TrialRecord

__all__ = [
    "CorruptTrialError",
    "CorruptTrialWarning",
    "EpisodeInfo",
    "ImportFormatError",
    "StoreError",
    "StoreMismatchError",
    "StoreSummary",
    "StoreWriteError",
    "TrialExistsError",
    "TrialNotFoundError",
    "TrialStore",
    "equal_time_snapshot_ticks",
    "export_rosbag",
    "import_csv",
    "import_rosbag",
]

FORMAT_VERSION = 1
"""Version of the store's own metadata (``meta/edgecut.json`` and the per-trial JSON)."""
CODEBASE_VERSION = "v3.0"
"""The LeRobot dataset format version the layout follows."""
CHUNKS_SIZE = 1000
"""Data files per ``data/chunk-NNN`` directory (LeRobot's default)."""
DATA_PATH = "data/chunk-{chunk_index:03d}/episode_{file_index:06d}.parquet"
"""``info.json``'s ``data_path``; ``file_index`` is the episode index."""
EPISODES_PATH = "meta/episodes/chunk-000/file-000.parquet"
TASKS_PATH = "meta/tasks.parquet"
INFO_PATH = "meta/info.json"
STORE_META_PATH = "meta/edgecut.json"
TASK = "scoop a fruit segment, cutting along the boundary between pulp and peel"
"""The one LeRobot task of every episode."""
TRIAL_META_KEY = b"edgecut.trial"
"""Parquet key-value metadata key of a data file's per-trial JSON."""
POSE_NAMES = ("x", "y", "z", "qw", "qx", "qy", "qz")
XYZ_NAMES = ("x", "y", "z")
ROOT_FRAME = "torso_lift_link"
_TMP_SUFFIX = ".tmp"
_EPISODE_FILE = re.compile(r"^episode_(\d{6,})\.parquet$")
_PARQUET_OPTIONS: dict[str, Any] = {
    "compression": "zstd",
    "compression_level": 3,
    "use_dictionary": False,
    "write_statistics": True,
    "write_page_checksum": True,
    "row_group_size": 1 << 24,
}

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
_JOINT_COLUMNS = ("observation.state", "observation.velocity", "observation.effort", "action")
_POSE_COLUMNS = ("observation.tool_pose", "nominal_pose", "commanded_pose")
_XYZ_COLUMNS = ("offset", "truth.force", "truth.edge")


# --------------------------------------------------------------------------------------
# Errors
# --------------------------------------------------------------------------------------


class StoreError(EdgecutError):
    """A problem with a :class:`TrialStore`; the message names the file."""


class StoreMismatchError(StoreError, ValueError):
    """The store holds trials of another configuration or campaign than the caller's."""


class StoreWriteError(StoreError, OSError):
    """A file of the store could not be written; what was stored before is untouched."""


class CorruptTrialError(StoreError, ValueError):
    """A trial's Parquet file is truncated, corrupted or not a trial file."""


class TrialExistsError(StoreError, FileExistsError):
    """A trial index is already stored and overwriting was not asked for."""


class TrialNotFoundError(StoreError, KeyError):
    """No trial of that index is stored."""

    def __str__(self) -> str:  # KeyError would otherwise quote the whole message
        return str(self.args[0])


class ImportFormatError(EdgecutError, ValueError):
    """A recording (rosbag2, MCAP, CSV) lacks what a trial needs; file and fields named."""


class CorruptTrialWarning(UserWarning):
    """A trial file was skipped because it is corrupt (see :attr:`TrialStore.corrupt`)."""


# --------------------------------------------------------------------------------------
# Results
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class EpisodeInfo:
    """The per-trial fields of a stored trial, read without decoding its frames.

    Attributes:
        index: Episode (trial) index.
        length: Number of ticks.
        seed: Trial seed.
        mode: ``"paper"``, ``"continuous"`` or ``"recorded"`` (imported).
        controller: Controller name.
        outcome: Outcome kind.
        outcome_time: Time of the decisive event (s).
        reason: Why.
        label: ``"peel"`` or ``"pulp"`` (``""`` for an unlabelled recording).
        config_hash: Scenario hash.
        snapshot_ticks: (24,) tick of each snapshot (-1 where missing), read-only.
        snapshots: (24, n_joints) efforts at the snapshots (N·m, NaN where missing),
            read-only.
        path: The trial's data file.
    """

    index: int
    length: int
    seed: int
    mode: str
    controller: str
    outcome: str
    outcome_time: float
    reason: str
    label: str
    config_hash: str
    snapshot_ticks: np.ndarray
    snapshots: np.ndarray
    path: Path


@dataclass(frozen=True)
class StoreSummary:
    """Counts over a store.

    Attributes:
        root: The store's directory.
        n_trials: Trials stored (corrupt files excluded).
        total_frames: Ticks over all trials.
        outcomes: Trials per outcome kind.
        labels: Trials per label.
        controllers: Trials per controller name.
        success_rate: Fraction of trials with outcome ``success`` (NaN when empty).
        config_hash: The store's scenario hash (``None`` if it has none).
        corrupt: Paths of the corrupt files skipped.
    """

    root: Path
    n_trials: int
    total_frames: int
    outcomes: dict[str, int]
    labels: dict[str, int]
    controllers: dict[str, int]
    success_rate: float
    config_hash: str | None
    corrupt: tuple[Path, ...]


@dataclass
class _Episode:
    """What the store keeps in memory of one trial's data file."""

    index: int
    path: Path
    length: int
    offset: int
    meta: dict[str, Any]

    def info(self) -> EpisodeInfo:
        ticks, snaps = _snapshots_of(self.meta)
        ticks.flags.writeable = False
        snaps.flags.writeable = False
        return EpisodeInfo(
            index=self.index,
            length=self.length,
            seed=int(self.meta["seed"]),
            mode=str(self.meta["mode"]),
            controller=str(self.meta["controller"]),
            outcome=str(self.meta["outcome"]),
            outcome_time=_float_from_json(self.meta["outcome_time"]),
            reason=str(self.meta["reason"]),
            label=str(self.meta["label"]),
            config_hash=str(self.meta["config_hash"]),
            snapshot_ticks=ticks,
            snapshots=snaps,
            path=self.path,
        )


# --------------------------------------------------------------------------------------
# Atomic files
# --------------------------------------------------------------------------------------


def _fsync_dir(directory: Path) -> None:
    try:
        fd = os.open(directory, os.O_RDONLY)
    except OSError:  # pragma: no cover - platforms without directory descriptors
        return
    try:
        with contextlib.suppress(OSError):
            os.fsync(fd)
    finally:
        os.close(fd)


def _atomic_write(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` so that ``path`` is either untouched or complete.

    Raises:
        StoreWriteError: If any step fails; the temporary file is removed.
    """
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=_TMP_SUFFIX, dir=path.parent)
    except OSError as exc:
        raise StoreWriteError(f"cannot write {str(path)!r}: {exc}") from None
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException as exc:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        if isinstance(exc, OSError):
            raise StoreWriteError(f"cannot write {str(path)!r}: {exc}") from None
        raise
    _fsync_dir(path.parent)


def _json_bytes(obj: Any, *, indent: int | None = None) -> bytes:
    return (json.dumps(obj, indent=indent, allow_nan=False, ensure_ascii=False) + "\n").encode()


def _parquet_bytes(table: pa.Table) -> bytes:
    sink = pa.BufferOutputStream()
    pq.write_table(table, sink, **_PARQUET_OPTIONS)
    return bytes(sink.getvalue().to_pybytes())


# --------------------------------------------------------------------------------------
# JSON of the per-trial fields
# --------------------------------------------------------------------------------------


def _jsonable(value: Any) -> Any:
    """A JSON-safe copy: numpy to Python, NaN to None, ±inf to "Infinity" / "-Infinity"."""
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return _jsonable(value.tolist())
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


def _float_from_json(value: Any) -> float:
    if value is None:
        return math.nan
    if isinstance(value, str):
        return {"Infinity": math.inf, "-Infinity": -math.inf}.get(value, math.nan)
    return float(value)


def _snapshots_of(meta: Mapping[str, Any]) -> tuple[np.ndarray, np.ndarray]:
    """The (m,) snapshot ticks and (m, k) snapshots of a trial's JSON (``None`` is NaN)."""
    ticks = np.array([int(v) for v in meta["snapshot_ticks"]], dtype=np.int64)
    rows = meta["snapshots"]
    width = len(rows[0]) if rows else 0
    snaps = np.array(
        [[_float_from_json(v) for v in row] for row in rows], dtype=np.float64
    ).reshape(len(rows), width)
    return ticks, snaps


def _trial_meta(index: int, record: TrialRecord) -> dict[str, Any]:
    return {
        "format_version": FORMAT_VERSION,
        "episode_index": int(index),
        "seed": int(record.seed),
        "mode": str(record.mode),
        "controller": str(record.controller),
        "outcome": str(record.outcome),
        "outcome_time": _jsonable(float(record.outcome_time)),
        "reason": str(record.reason),
        "label": str(record.label),
        "config_hash": str(record.config_hash),
        "snapshot_ticks": [int(v) for v in np.asarray(record.snapshot_ticks).ravel()],
        "snapshots": _jsonable(np.asarray(record.snapshots, dtype=np.float64)),
        "truth": list(record.truth),
        "events": _jsonable(list(record.events)),
    }


# --------------------------------------------------------------------------------------
# Record <-> Arrow table
# --------------------------------------------------------------------------------------


def _check_record(record: TrialRecord, what: str) -> int:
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


def _encode(index: int, record: TrialRecord, offset: int) -> bytes:
    """The Parquet bytes of one trial's data file."""
    n = len(record.t)
    frames = np.arange(n, dtype=np.int64)
    columns: dict[str, pa.Array] = {
        "timestamp": _column(np.asarray(record.t, dtype=np.float64)),
        "frame_index": pa.array(frames),
        "episode_index": pa.array(np.full(n, index, dtype=np.int64)),
        "index": pa.array(frames + offset),
        "task_index": pa.array(np.zeros(n, dtype=np.int64)),
    }
    for attr, name in _TICK_COLUMNS:
        columns[name] = _column(np.asarray(getattr(record, attr)))
    for key, arr in record.truth.items():
        columns[f"truth.{key}"] = _column(np.asarray(arr))
    meta = json.dumps(_trial_meta(index, record), allow_nan=False)
    table = pa.table(columns).replace_schema_metadata({TRIAL_META_KEY: meta.encode()})
    return _parquet_bytes(table)


def _to_numpy(col: pa.ChunkedArray) -> np.ndarray:
    arr = col.combine_chunks()
    if pa.types.is_fixed_size_list(arr.type):
        width = arr.type.list_size
        flat = arr.flatten().to_numpy(zero_copy_only=False)
        return np.array(flat, copy=True).reshape(-1, width)
    return np.array(arr.to_numpy(zero_copy_only=False), copy=True)


def _decode(table: pa.Table, path: Path) -> TrialRecord:
    meta = _meta_of_schema(table.schema, path)
    get = table.column
    truth = {key: _to_numpy(get(f"truth.{key}")) for key in meta["truth"]}
    ticks, snaps = _snapshots_of(meta)
    arrays = {attr: _to_numpy(get(name)) for attr, name in _TICK_COLUMNS}
    return TrialRecord(
        seed=int(meta["seed"]),
        mode=str(meta["mode"]),
        controller=str(meta["controller"]),
        t=_to_numpy(get("timestamp")),
        snapshot_ticks=ticks,
        snapshots=snaps,
        outcome=str(meta["outcome"]),
        outcome_time=_float_from_json(meta["outcome_time"]),
        reason=str(meta["reason"]),
        label=str(meta["label"]),
        truth=truth,
        events=list(meta["events"]),
        config_hash=str(meta["config_hash"]),
        **arrays,
    )


def _meta_of_schema(schema: pa.Schema, path: Path) -> dict[str, Any]:
    raw = (schema.metadata or {}).get(TRIAL_META_KEY)
    if raw is None:
        raise CorruptTrialError(
            f"{str(path)!r} is not an edgecut trial file: its Parquet metadata has no "
            f"{TRIAL_META_KEY.decode()!r} entry"
        )
    try:
        meta = json.loads(raw)
    except ValueError as exc:
        raise CorruptTrialError(f"{str(path)!r}: the trial metadata is not JSON ({exc})") from None
    version = meta.get("format_version") if isinstance(meta, dict) else None
    if not isinstance(version, int) or not 1 <= version <= FORMAT_VERSION:
        raise CorruptTrialError(
            f"{str(path)!r}: trial metadata format_version must be 1..{FORMAT_VERSION}; "
            f"got {version!r}"
        )
    return meta


# --------------------------------------------------------------------------------------
# The store
# --------------------------------------------------------------------------------------


def _check_index(index: Any) -> int:
    if isinstance(index, bool) or not isinstance(index, (int, np.integer)) or index < 0:
        raise InvalidValueError(f"trial index must be a non-negative int; got {index!r}")
    return int(index)


class TrialStore:
    """A directory of trials, one crash-safe Parquet file each (LeRobot v3 layout).

    Args:
        root: The store's directory; created (with its metadata) if it does not exist or
            is empty.
        config_hash: The caller's scenario hash (:meth:`edgecut.config.Scenario.config_hash`).
            A new store records it; an existing store with another hash (or holding trials
            of another hash) is refused with :class:`StoreMismatchError`. ``None`` opens
            any store (to read it).
        campaign: A JSON-safe description of the campaign writing the store
            (:meth:`edgecut.campaign.TrialSpec.description`). Recorded by a new store; an
            existing store with a different description is refused with
            :class:`StoreMismatchError`, so a resumed campaign cannot mix in trials of
            another seed, DMP or controller.
        robot_type: LeRobot's ``robot_type``.
        joint_names: Names of the joint columns (default: the PR2 right arm's seven).

    Attributes:
        root: The directory.
        corrupt: Data files found truncated or corrupted and skipped (each also reported
            by a :class:`CorruptTrialWarning`).

    Raises:
        StoreError: If ``root`` is a non-empty directory that is not a store, or its
            ``meta/edgecut.json`` is unreadable.
        StoreMismatchError: See ``config_hash`` and ``campaign``.

    Only one process may write a store at a time; any number may read it.

    Example::

        store = TrialStore("runs/open_loop", config_hash=scenario.config_hash())
        store.write(0, record)
        store.read(0).effort.dtype   # float64, the same bits as record.effort
    """

    def __init__(
        self,
        root: str | os.PathLike[str],
        *,
        config_hash: str | None = None,
        campaign: Mapping[str, Any] | None = None,
        robot_type: str = "pr2",
        joint_names: Sequence[str] | None = None,
    ) -> None:
        self.root = Path(root)
        self.corrupt: list[Path] = []
        self._episodes: dict[int, _Episode] = {}
        meta_path = self.root / STORE_META_PATH
        if meta_path.exists():
            self._meta = self._load_store_meta(meta_path)
        else:
            if self.root.exists() and not _only_leftovers(self.root):
                raise StoreError(
                    f"{str(self.root)!r} is not empty and has no {STORE_META_PATH}: it is not "
                    "a trial store (choose an empty or new directory)"
                )
            self._meta = {
                "format": "edgecut.TrialStore",
                "format_version": FORMAT_VERSION,
                "layout": f"LeRobot {CODEBASE_VERSION}, one data file per episode",
                "config_hash": None,
                "campaign": None,
                "robot_type": str(robot_type),
                "joint_names": list(PR2_JOINT_NAMES if joint_names is None else joint_names),
            }
            self._write_store_meta()
            _atomic_write(self.root / TASKS_PATH, _tasks_bytes())
            self._write_index_meta()
        self._scan()
        self.bind(config_hash, campaign)

    # ------------------------------------------------------------------ identity
    @property
    def config_hash(self) -> str | None:
        """The scenario hash the store's trials ran with (``None`` if not recorded)."""
        value = self._meta.get("config_hash")
        return None if value is None else str(value)

    @property
    def campaign(self) -> dict[str, Any] | None:
        """The campaign description recorded in ``meta/edgecut.json`` (a copy)."""
        value = self._meta.get("campaign")
        return None if value is None else json.loads(json.dumps(value))

    @property
    def joint_names(self) -> tuple[str, ...]:
        """Names of the joint columns."""
        return tuple(self._meta["joint_names"])

    def _load_store_meta(self, path: Path) -> dict[str, Any]:
        try:
            meta = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError) as exc:
            raise StoreError(f"cannot read store metadata {str(path)!r}: {exc}") from None
        if not isinstance(meta, dict) or meta.get("format") != "edgecut.TrialStore":
            raise StoreError(f"{str(path)!r} is not the metadata of an edgecut trial store")
        version = meta.get("format_version")
        if not isinstance(version, int) or not 1 <= version <= FORMAT_VERSION:
            raise StoreError(
                f"{str(path)!r}: format_version must be 1..{FORMAT_VERSION} (this edgecut); "
                f"got {version!r}"
            )
        return meta

    def _write_store_meta(self) -> None:
        _atomic_write(self.root / STORE_META_PATH, _json_bytes(self._meta, indent=2))

    def bind(self, config_hash: str | None, campaign: Mapping[str, Any] | None = None) -> None:
        """Check the store against the caller's config hash and campaign; record them if new.

        Args:
            config_hash: See :class:`TrialStore`.
            campaign: See :class:`TrialStore`.

        Raises:
            StoreMismatchError: If the store holds another configuration or campaign.
        """
        changed = False
        if config_hash is not None:
            config_hash = str(config_hash)
            stored = self.config_hash
            if stored is not None and stored != config_hash:
                raise StoreMismatchError(
                    f"store {str(self.root)!r} holds trials of configuration {stored}; the "
                    f"caller's configuration is {config_hash}. Use another directory for "
                    "another scenario."
                )
            others = sorted(
                {
                    e.meta["config_hash"]
                    for e in self._episodes.values()
                    if e.meta["config_hash"] not in ("", config_hash)
                }
            )
            if others:
                raise StoreMismatchError(
                    f"store {str(self.root)!r} holds trials of configuration(s) {others}; the "
                    f"caller's configuration is {config_hash}"
                )
            if stored is None:
                self._meta["config_hash"] = config_hash
                changed = True
        if campaign is not None:
            given = json.loads(json.dumps(_jsonable(dict(campaign)), sort_keys=True))
            stored_campaign = self._meta.get("campaign")
            if stored_campaign is None:
                self._meta["campaign"] = given
                changed = True
            elif stored_campaign != given:
                keys = sorted(set(stored_campaign) | set(given))
                diff = [
                    f"{k}: stored {stored_campaign.get(k)!r}, given {given.get(k)!r}"
                    for k in keys
                    if stored_campaign.get(k) != given.get(k)
                ]
                raise StoreMismatchError(
                    f"store {str(self.root)!r} was written by another campaign ("
                    + "; ".join(diff)
                    + "). Resume only with the same campaign, or use another directory."
                )
        if changed:
            self._write_store_meta()

    # ------------------------------------------------------------------ scanning
    def _data_path(self, index: int) -> Path:
        return self.root / DATA_PATH.format(chunk_index=index // CHUNKS_SIZE, file_index=index)

    def _scan(self) -> None:
        data = self.root / "data"
        if not data.is_dir():
            return
        for path in sorted(data.glob("chunk-*/episode_*.parquet")):
            m = _EPISODE_FILE.match(path.name)
            if m is None:
                continue
            index = int(m.group(1))
            if path != self._data_path(index):
                self._report_corrupt(path, f"it belongs in {self._data_path(index)}")
                continue
            try:
                self._episodes[index] = _load_episode(index, path)
            except CorruptTrialError as exc:
                self._report_corrupt(path, str(exc))

    def _report_corrupt(self, path: Path, why: str) -> None:
        if path not in self.corrupt:
            self.corrupt.append(path)
        warnings.warn(
            f"skipping corrupt trial file {str(path)!r}: {why}", CorruptTrialWarning, stacklevel=3
        )

    def remove_temporary_files(self) -> list[Path]:
        """Delete the temporary files a killed writer left behind; return their paths.

        Call it only when no other process writes the store (a campaign does at its start).
        """
        removed = []
        for pattern in ("data/chunk-*/.*" + _TMP_SUFFIX, "meta/.*" + _TMP_SUFFIX):
            for path in sorted(self.root.glob(pattern)):
                with contextlib.suppress(OSError):
                    path.unlink()
                    removed.append(path)
        for path in sorted(self.root.glob("meta/episodes/chunk-*/.*" + _TMP_SUFFIX)):
            with contextlib.suppress(OSError):
                path.unlink()
                removed.append(path)
        return removed

    # ------------------------------------------------------------------ mapping API
    def indices(self) -> list[int]:
        """The stored trial indices, ascending."""
        return sorted(self._episodes)

    def __len__(self) -> int:
        return len(self._episodes)

    def __contains__(self, index: object) -> bool:
        if isinstance(index, bool) or not isinstance(index, (int, np.integer)):
            return False
        return int(index) in self._episodes

    def __repr__(self) -> str:
        return f"TrialStore({str(self.root)!r}, n_trials={len(self)})"

    def path_of(self, index: int) -> Path:
        """The data file of trial ``index`` (whether or not it is stored)."""
        return self._data_path(_check_index(index))

    # ------------------------------------------------------------------ writing
    def write(self, index: int, record: TrialRecord, *, overwrite: bool = False) -> Path:
        """Store a trial as episode ``index``, crash-safely, then update the metadata.

        Args:
            index: The trial's index in its campaign (the episode index).
            record: The trial.
            overwrite: Replace a trial already stored under ``index``.

        Returns:
            The trial's data file.

        Raises:
            InvalidValueError: If ``index`` is not a non-negative int.
            ShapeError: If the record's arrays do not have one row per tick.
            TrialExistsError: If ``index`` is stored and ``overwrite`` is false.
            StoreMismatchError: If the record's config hash differs from the store's.
            StoreWriteError: If a file cannot be written. A failure while writing the
                trial's own file leaves the store as it was.
        """
        index = _check_index(index)
        _check_record(record, f"trial {index}")
        path = self._data_path(index)
        if index in self._episodes and not overwrite:
            raise TrialExistsError(
                f"trial {index} is already stored in {str(path)!r}; pass overwrite=True to "
                "replace it"
            )
        stored = self.config_hash
        if stored is not None and record.config_hash and record.config_hash != stored:
            raise StoreMismatchError(
                f"trial {index} ran with configuration {record.config_hash}; store "
                f"{str(self.root)!r} holds configuration {stored}"
            )
        lengths = {i: e.length for i, e in self._episodes.items()}
        lengths[index] = len(record.t)
        offset = _offsets(lengths)[index]
        data = _encode(index, record, offset)
        _atomic_write(path, data)
        self._episodes[index] = _Episode(
            index, path, len(record.t), offset, json.loads(json.dumps(_trial_meta(index, record)))
        )
        if path in self.corrupt:
            self.corrupt.remove(path)
        self.sync()
        return path

    def sync(self) -> None:
        """Make the derived files consistent with the trials present.

        Rewrites (atomically) every data file whose LeRobot ``index`` column is not
        contiguous with the trials before it, then ``meta/episodes`` and, last,
        ``meta/info.json`` (and ``meta/tasks.parquet`` if a crash left it unwritten).
        :meth:`write` calls it; call it after a crash to repair.
        """
        if not (self.root / TASKS_PATH).exists():  # a store killed while being created
            _atomic_write(self.root / TASKS_PATH, _tasks_bytes())
        expected = _offsets({i: e.length for i, e in self._episodes.items()})
        for i in sorted(self._episodes):
            ep = self._episodes[i]
            if ep.offset != expected[i]:
                record = self._read_episode(ep)
                _atomic_write(ep.path, _encode(i, record, expected[i]))
                ep.offset = expected[i]
        self._write_index_meta()

    def _write_index_meta(self) -> None:
        episodes = [self._episodes[i] for i in sorted(self._episodes)]
        _atomic_write(self.root / EPISODES_PATH, _episodes_bytes(episodes))
        _atomic_write(self.root / INFO_PATH, _json_bytes(self._info(episodes), indent=4))

    def _info(self, episodes: list[_Episode]) -> dict[str, Any]:
        features: dict[str, Any] = {}
        fps = 0
        for ep in episodes:  # the first readable trial describes the dataset
            try:
                schema = pq.read_schema(ep.path)
                t = _to_numpy(pq.read_table(ep.path, columns=["timestamp"]).column(0))
            except (OSError, pa.ArrowException):
                continue
            features = _features(schema, self.joint_names)
            if len(t) > 1:
                dt = float(np.median(np.diff(t)))
                fps = int(round(1.0 / dt)) if dt > 0 else 0
            break
        n = len(episodes)
        frames = sum(e.length for e in episodes)
        return {
            "codebase_version": CODEBASE_VERSION,
            "robot_type": self._meta.get("robot_type", "pr2"),
            "total_episodes": n,
            "total_frames": frames,
            "total_tasks": 1,
            "chunks_size": CHUNKS_SIZE,
            "data_files_size_in_mb": 100,
            "video_files_size_in_mb": 500,
            "fps": fps,
            "splits": {"train": f"0:{n}"},
            "data_path": DATA_PATH,
            "video_path": None,
            "features": features,
        }

    # ------------------------------------------------------------------ reading
    def read(self, index: int) -> TrialRecord:
        """Load trial ``index``, every array exactly as written (float64 stays float64).

        Raises:
            TrialNotFoundError: If no such trial is stored.
            CorruptTrialError: If its file is corrupt (it is then dropped from the store's
                index and listed in :attr:`corrupt`).
        """
        index = _check_index(index)
        ep = self._episodes.get(index)
        if ep is None:
            raise TrialNotFoundError(
                f"trial {index} is not in store {str(self.root)!r} ({len(self)} trials stored)"
            )
        try:
            return self._read_episode(ep)
        except CorruptTrialError:
            del self._episodes[index]
            if ep.path not in self.corrupt:
                self.corrupt.append(ep.path)
            raise

    def _read_episode(self, ep: _Episode) -> TrialRecord:
        try:
            table = pq.read_table(ep.path, page_checksum_verification=True)
            return _decode(table, ep.path)
        except CorruptTrialError:
            raise
        except (OSError, pa.ArrowException, KeyError, ValueError, TypeError) as exc:
            raise CorruptTrialError(
                f"trial {ep.index}: {str(ep.path)!r} is corrupt: {type(exc).__name__}: {exc}"
            ) from None

    def records(self) -> Iterator[TrialRecord]:
        """Yield every stored trial in index order, skipping (with a warning) corrupt ones."""
        for index in self.indices():
            try:
                yield self.read(index)
            except CorruptTrialError as exc:
                warnings.warn(f"skipping corrupt trial: {exc}", CorruptTrialWarning, stacklevel=2)

    def episodes(self) -> list[EpisodeInfo]:
        """The per-trial fields (label, outcome, snapshots...) of every trial, index order.

        Cheap: read from the files' metadata, the frames are not decoded.
        """
        return [self._episodes[i].info() for i in self.indices()]

    def summary(self) -> StoreSummary:
        """Counts of trials, frames, outcomes, labels and controllers."""
        eps = [self._episodes[i] for i in self.indices()]

        def count(key: str) -> dict[str, int]:
            out: dict[str, int] = {}
            for e in eps:
                k = str(e.meta[key])
                out[k] = out.get(k, 0) + 1
            return dict(sorted(out.items()))

        outcomes = count("outcome")
        return StoreSummary(
            root=self.root,
            n_trials=len(eps),
            total_frames=sum(e.length for e in eps),
            outcomes=outcomes,
            labels=count("label"),
            controllers=count("controller"),
            success_rate=outcomes.get("success", 0) / len(eps) if eps else math.nan,
            config_hash=self.config_hash,
            corrupt=tuple(self.corrupt),
        )


def _only_leftovers(root: Path) -> bool:
    """Whether ``root`` holds nothing but directories and temporary files of a killed writer.

    (A store killed while it was being created.)
    """
    return all(
        p.is_dir() or (p.name.startswith(".") and p.name.endswith(_TMP_SUFFIX))
        for p in root.rglob("*")
    )


def _offsets(lengths: Mapping[int, int]) -> dict[int, int]:
    out: dict[int, int] = {}
    total = 0
    for i in sorted(lengths):
        out[i] = total
        total += lengths[i]
    return out


def _load_episode(index: int, path: Path) -> _Episode:
    try:
        md = pq.read_metadata(path)
    except (OSError, pa.ArrowException) as exc:
        raise CorruptTrialError(f"{str(path)!r} is truncated or not Parquet: {exc}") from None
    meta = _meta_of_schema(md.schema.to_arrow_schema(), path)
    if meta.get("episode_index") != index:
        raise CorruptTrialError(
            f"{str(path)!r} holds episode {meta.get('episode_index')!r}, not {index}"
        )
    if md.num_rows < 1:
        raise CorruptTrialError(f"{str(path)!r} has no frames")
    offset = None
    if md.num_row_groups == 1:
        rg = md.row_group(0)
        for j in range(rg.num_columns):
            col = rg.column(j)
            if col.path_in_schema == "index" and col.statistics is not None:
                if col.statistics.has_min_max:
                    offset = int(col.statistics.min)
    if offset is None:
        try:
            offset = int(pq.read_table(path, columns=["index"]).column(0)[0].as_py())
        except (OSError, pa.ArrowException, KeyError, IndexError) as exc:
            raise CorruptTrialError(f"{str(path)!r}: cannot read its index column: {exc}") from None
    return _Episode(index, path, int(md.num_rows), offset, meta)


def _episodes_bytes(episodes: list[_Episode]) -> bytes:
    offsets = _offsets({e.index: e.length for e in episodes})
    idx = [e.index for e in episodes]
    snapshots = [_snapshots_of(e.meta)[1] for e in episodes]

    def ints(values: Iterable[int]) -> pa.Array:
        return pa.array(list(values), type=pa.int64())

    def strs(key: str) -> pa.Array:
        return pa.array([str(e.meta[key]) for e in episodes], type=pa.string())

    table = pa.table(
        {
            "episode_index": ints(idx),
            "tasks": pa.array([[TASK] for _ in episodes], type=pa.list_(pa.string())),
            "length": ints(e.length for e in episodes),
            "data/chunk_index": ints(i // CHUNKS_SIZE for i in idx),
            "data/file_index": ints(idx),
            "dataset_from_index": ints(offsets[e.index] for e in episodes),
            "dataset_to_index": ints(offsets[e.index] + e.length for e in episodes),
            "meta/episodes/chunk_index": ints(0 for _ in episodes),
            "meta/episodes/file_index": ints(0 for _ in episodes),
            "label": strs("label"),
            "outcome": strs("outcome"),
            "outcome_time": pa.array(
                [_float_from_json(e.meta["outcome_time"]) for e in episodes], type=pa.float64()
            ),
            "reason": strs("reason"),
            "seed": ints(int(e.meta["seed"]) for e in episodes),
            "controller": strs("controller"),
            "mode": strs("mode"),
            "config_hash": strs("config_hash"),
            "snapshot_ticks": pa.array(
                [[int(v) for v in e.meta["snapshot_ticks"]] for e in episodes],
                type=pa.list_(pa.int64()),
            ),
            "snapshots": pa.array(
                [snaps.ravel().tolist() for snaps in snapshots], type=pa.list_(pa.float64())
            ),
            "n_joints": ints(snaps.shape[1] for snaps in snapshots),
        }
    )
    return _parquet_bytes(table)


def _tasks_bytes() -> bytes:
    # pandas metadata makes ``pd.read_parquet`` index the table by task, as LeRobot expects.
    pandas_meta = {
        "index_columns": ["task"],
        "column_indexes": [
            {
                "name": None,
                "field_name": None,
                "pandas_type": "unicode",
                "numpy_type": "object",
                "metadata": {"encoding": "UTF-8"},
            }
        ],
        "columns": [
            {
                "name": "task_index",
                "field_name": "task_index",
                "pandas_type": "int64",
                "numpy_type": "int64",
                "metadata": None,
            },
            {
                "name": "task",
                "field_name": "task",
                "pandas_type": "unicode",
                "numpy_type": "object",
                "metadata": None,
            },
        ],
        "creator": {"library": "edgecut"},
        "pandas_version": "2.0.0",
    }
    table = pa.table(
        {"task_index": pa.array([0], type=pa.int64()), "task": pa.array([TASK])}
    ).replace_schema_metadata({b"pandas": json.dumps(pandas_meta).encode()})
    return _parquet_bytes(table)


def _features(schema: pa.Schema, joint_names: Sequence[str]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for field in schema:
        typ = field.type
        if pa.types.is_fixed_size_list(typ):
            dtype = np.dtype(typ.value_type.to_pandas_dtype()).name
            shape = [int(typ.list_size)]
        else:
            dtype = np.dtype(typ.to_pandas_dtype()).name
            shape = [1]
        names: Any = None
        if field.name in _JOINT_COLUMNS:
            names = list(joint_names) if len(joint_names) == shape[0] else None
        elif field.name in _POSE_COLUMNS and shape[0] == len(POSE_NAMES):
            names = list(POSE_NAMES)
        elif field.name in _XYZ_COLUMNS and shape[0] == 3:
            names = list(XYZ_NAMES)
        feature: dict[str, Any] = {"dtype": dtype, "shape": shape, "names": names}
        if field.name == "truth.medium":
            from edgecut.media import MEDIUM_NAMES

            feature["info"] = {"codes": list(MEDIUM_NAMES)}
        out[field.name] = feature
    return out


# --------------------------------------------------------------------------------------
# Snapshots of imported recordings
# --------------------------------------------------------------------------------------


def equal_time_snapshot_ticks(t: npt.ArrayLike, n_snapshots: int = N_SNAPSHOTS) -> np.ndarray:
    """The ticks of ``n_snapshots`` snapshots at equally spaced times over a recording.

    Snapshot ``k`` ends segment ``k`` of ``n_snapshots`` equal segments of
    ``[t[0], t[-1]]``: its tick is the (fractional) tick of the time
    ``t[0] + (k + 1) (t[-1] - t[0]) / n_snapshots``, interpolated in ``t``, rounded to the
    nearest (half to even). On a uniformly sampled recording of ``m + 1`` samples that is
    ``round((k + 1) * (m / n_snapshots))``, the rule :func:`edgecut.trial.run_trial`
    applies to its ``m`` path ticks (a fractional tick within 1e-6 of it is taken as it,
    so float noise in ``t`` cannot move a tie).

    Args:
        t: (n,) increasing sample times (s).
        n_snapshots: Number of snapshots (>= 1).

    Returns:
        (n_snapshots,) int64 tick indices in ``[0, n - 1]``.

    Raises:
        ShapeError: If ``t`` is not one-dimensional and non-empty.
    """
    times = np.asarray(t, dtype=np.float64)
    if times.ndim != 1 or len(times) == 0:
        raise ShapeError(f"t must have shape (n,) with n >= 1; got shape {times.shape}")
    if isinstance(n_snapshots, bool) or not isinstance(n_snapshots, int) or n_snapshots < 1:
        raise InvalidValueError(f"n_snapshots must be an int >= 1; got {n_snapshots!r}")
    m = len(times) - 1
    if m == 0:
        return np.zeros(n_snapshots, dtype=np.int64)
    k = np.arange(1, n_snapshots + 1)
    targets = times[0] + (k / n_snapshots) * (times[-1] - times[0])
    frac = np.interp(targets, times, np.arange(m + 1, dtype=np.float64))
    seg_len = m / n_snapshots
    uniform = k * seg_len
    frac = np.where(np.abs(frac - uniform) < 1e-6, uniform, frac)
    return np.clip(np.round(frac), 0, m).astype(np.int64)


def _snapshots(effort: np.ndarray, ticks: np.ndarray) -> np.ndarray:
    out = np.full((len(ticks), effort.shape[1]), np.nan)
    ok = (ticks >= 0) & (ticks < len(effort))
    out[ok] = effort[ticks[ok]]
    return out


# --------------------------------------------------------------------------------------
# rosbag2 / MCAP
# --------------------------------------------------------------------------------------

_TOPICS = {
    "joint_states": "/joint_states",
    "joint_command": "/joint_command",
    "tool_pose": "/tool_pose",
    "nominal_pose": "/nominal_pose",
    "commanded_pose": "/commanded_pose",
    "offset": "/offset",
    "belief": "/belief",
    "trial": "/edgecut/trial",
}
_JOINT_STATE = "sensor_msgs/msg/JointState"
_POSE_STAMPED = "geometry_msgs/msg/PoseStamped"
_VECTOR3_STAMPED = "geometry_msgs/msg/Vector3Stamped"
_FLOAT64 = "std_msgs/msg/Float64"
_STRING = "std_msgs/msg/String"
_TRIAL_GAP_NS = 1_000_000_000


def _typestore() -> Any:
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_HUMBLE)


def _records_of(
    source: TrialStore | TrialRecord | Iterable[TrialRecord],
) -> Iterator[tuple[int, TrialRecord]]:
    if isinstance(source, TrialStore):
        for index in source.indices():
            try:
                yield index, source.read(index)
            except CorruptTrialError as exc:
                warnings.warn(f"skipping corrupt trial: {exc}", CorruptTrialWarning, stacklevel=3)
    elif isinstance(source, TrialRecord):
        yield 0, source
    else:
        yield from enumerate(source)


def export_rosbag(
    source: TrialStore | TrialRecord | Iterable[TrialRecord],
    path: str | os.PathLike[str],
    fmt: Literal["mcap", "sqlite3"] = "mcap",
    *,
    joint_names: Sequence[str] | None = None,
) -> Path:
    """Write trials to one rosbag2 bag (MCAP or SQLite storage), one after the other.

    Topics (ROS 2 Humble message types): ``/joint_states`` (``sensor_msgs/msg/JointState``:
    name, position ``q``, velocity ``dq``, effort), ``/joint_command`` (JointState,
    position = ``q_target``), ``/tool_pose``, ``/nominal_pose``, ``/commanded_pose``
    (``geometry_msgs/msg/PoseStamped`` in ``torso_lift_link``), ``/offset``
    (``geometry_msgs/msg/Vector3Stamped``), ``/belief`` (``std_msgs/msg/Float64``) and
    ``/edgecut/trial`` (``std_msgs/msg/String``: one JSON message at the start of each
    trial with its index, seed, label, outcome, snapshot ticks and events). Trial ``k``
    starts 1 s after trial ``k - 1`` ends; stamps are in whole nanoseconds.

    Args:
        source: A store (every trial, episode index kept), one record, or records
            (numbered from 0).
        path: The bag directory to create (it must not exist).
        fmt: ``"mcap"`` or ``"sqlite3"`` storage.
        joint_names: Joint names in the messages (default: the store's, else the PR2's).

    Returns:
        The bag directory.

    Raises:
        InvalidValueError: If ``fmt`` is unknown.
        StoreWriteError: If the bag cannot be written (for example ``path`` exists); a
            partly written bag is removed.
        ShapeError: If a record's arrays do not have one row per tick (no bag is left).

    A corrupt trial of a store is skipped with a :class:`CorruptTrialWarning`.
    """
    from rosbags.rosbag2 import StoragePlugin, Writer, WriterError

    plugins = {"mcap": StoragePlugin.MCAP, "sqlite3": StoragePlugin.SQLITE3}
    if fmt not in plugins:
        raise InvalidValueError(f"fmt must be one of {sorted(plugins)}; got {fmt!r}")
    out = Path(path)
    if joint_names is None:
        joint_names = source.joint_names if isinstance(source, TrialStore) else PR2_JOINT_NAMES
    names = [str(n) for n in joint_names]
    if out.exists():
        raise StoreWriteError(f"cannot write bag {str(out)!r}: the path already exists")
    ts = _typestore()
    types = ts.types
    try:
        with Writer(out, version=9, storage_plugin=plugins[fmt]) as writer:
            conns = {
                "joint_states": writer.add_connection(
                    _TOPICS["joint_states"], _JOINT_STATE, typestore=ts
                ),
                "joint_command": writer.add_connection(
                    _TOPICS["joint_command"], _JOINT_STATE, typestore=ts
                ),
                "tool_pose": writer.add_connection(
                    _TOPICS["tool_pose"], _POSE_STAMPED, typestore=ts
                ),
                "nominal_pose": writer.add_connection(
                    _TOPICS["nominal_pose"], _POSE_STAMPED, typestore=ts
                ),
                "commanded_pose": writer.add_connection(
                    _TOPICS["commanded_pose"], _POSE_STAMPED, typestore=ts
                ),
                "offset": writer.add_connection(_TOPICS["offset"], _VECTOR3_STAMPED, typestore=ts),
                "belief": writer.add_connection(_TOPICS["belief"], _FLOAT64, typestore=ts),
                "trial": writer.add_connection(_TOPICS["trial"], _STRING, typestore=ts),
            }
            base = _TRIAL_GAP_NS
            for index, rec in _records_of(source):
                _check_record(rec, f"trial {index}")
                base = _write_trial(writer, conns, ts, types, index, rec, names, base)
    except BaseException as exc:
        shutil.rmtree(out, ignore_errors=True)  # no partial bag: it did not exist before
        if isinstance(exc, (WriterError, OSError)):
            raise StoreWriteError(f"cannot write bag {str(out)!r}: {exc}") from None
        raise
    return out


def _write_trial(
    writer: Any,
    conns: dict[str, Any],
    ts: Any,
    types: Any,
    index: int,
    rec: TrialRecord,
    names: list[str],
    base: int,
) -> int:
    header_t, time_t = types["std_msgs/msg/Header"], types["builtin_interfaces/msg/Time"]
    joint_state, pose_stamped = types[_JOINT_STATE], types[_POSE_STAMPED]
    pose_t, point_t = types["geometry_msgs/msg/Pose"], types["geometry_msgs/msg/Point"]
    quat_t, vec3_t = types["geometry_msgs/msg/Quaternion"], types["geometry_msgs/msg/Vector3"]
    v3s_t, f64_t, str_t = types[_VECTOR3_STAMPED], types[_FLOAT64], types[_STRING]
    t = np.asarray(rec.t, dtype=np.float64)
    stamps = base + np.round((t - t[0]) * 1e9).astype(np.int64)
    meta = _trial_meta(index, rec)
    meta["t0"] = float(t[0])
    meta["joint_names"] = names
    del meta["format_version"]
    ser = ts.serialize_cdr
    writer.write(  # 1 ns before the trial's first tick: it opens the trial in any reader
        conns["trial"],
        int(stamps[0]) - 1,
        ser(str_t(data=json.dumps(meta, allow_nan=False)), _STRING),
    )
    q, dq, effort = (np.asarray(getattr(rec, a), dtype=np.float64) for a in ("q", "dq", "effort"))
    q_target = np.asarray(rec.q_target, dtype=np.float64)
    poses = {
        k: np.asarray(getattr(rec, a), dtype=np.float64)
        for k, a in (
            ("tool_pose", "tool"),
            ("nominal_pose", "nominal"),
            ("commanded_pose", "commanded"),
        )
    }
    offset = np.asarray(rec.offset, dtype=np.float64)
    belief = np.asarray(rec.belief, dtype=np.float64)
    row_names = names if len(names) == q.shape[1] else [f"joint{j}" for j in range(q.shape[1])]
    empty = np.zeros(0)
    for k in range(len(t)):
        ns = int(stamps[k])
        sec, nsec = divmod(ns, 1_000_000_000)
        head = header_t(stamp=time_t(sec=sec, nanosec=nsec), frame_id=ROOT_FRAME)
        writer.write(
            conns["joint_states"],
            ns,
            ser(
                joint_state(
                    header=head, name=row_names, position=q[k], velocity=dq[k], effort=effort[k]
                ),
                _JOINT_STATE,
            ),
        )
        writer.write(
            conns["joint_command"],
            ns,
            ser(
                joint_state(
                    header=head, name=row_names, position=q_target[k], velocity=empty, effort=empty
                ),
                _JOINT_STATE,
            ),
        )
        for key, arr in poses.items():
            p = arr[k]
            msg = pose_stamped(
                header=head,
                pose=pose_t(
                    position=point_t(x=p[0], y=p[1], z=p[2]),
                    orientation=quat_t(x=p[4], y=p[5], z=p[6], w=p[3]),
                ),
            )
            writer.write(conns[key], ns, ser(msg, _POSE_STAMPED))
        o = offset[k]
        writer.write(
            conns["offset"],
            ns,
            ser(v3s_t(header=head, vector=vec3_t(x=o[0], y=o[1], z=o[2])), _VECTOR3_STAMPED),
        )
        writer.write(conns["belief"], ns, ser(f64_t(data=float(belief[k])), _FLOAT64))
    return int(stamps[-1]) + _TRIAL_GAP_NS


def import_rosbag(
    path: str | os.PathLike[str],
    joint_names: Sequence[str] | None = None,
    *,
    topic: str | None = None,
    label: str | None = None,
    outcome: str | None = None,
) -> list[TrialRecord]:
    """Read trials from a rosbag2 bag (directory, ``.mcap`` or ``.db3`` file).

    The joint states (``sensor_msgs/msg/JointState``, on ``topic``, else ``/joint_states``,
    else the bag's only JointState topic) give ``t``, ``q``, ``dq`` and the efforts. A bag
    written by :func:`export_rosbag` is split into its trials at the ``/edgecut/trial``
    messages, whose JSON restores the label, outcome, seed, snapshot ticks and events, and
    its other topics restore ``q_target``, the poses, the offset and the belief. In any
    other bag the whole recording is one trial; what it lacks is NaN, ``label`` and
    ``outcome`` come from the arguments (default ``""`` and ``"unknown"``), and the
    24-snapshot trace samples the efforts at 24 equally spaced times
    (:func:`equal_time_snapshot_ticks`). Times are relative to the trial's first joint
    state (header stamp, or the bag's receive time where the stamp is zero), in s.

    Args:
        path: The bag.
        joint_names: Joints to read, in this order; default: the names of the bag's
            metadata, else the PR2 right arm's if all present, else every joint of the
            first message.
        topic: The JointState topic.
        label: Label of a trial without ``/edgecut/trial`` metadata.
        outcome: Outcome of a trial without metadata.

    Returns:
        The trials, in the bag's order.

    Raises:
        ImportFormatError: If the bag has no JointState topic, its messages carry no
            efforts, or a joint is missing; the file and topic are named.
    """
    from rosbags.rosbag2 import Reader, ReaderError

    src = Path(path)
    ts = _typestore()
    try:
        reader = Reader(src)
        reader.open()
    except (ReaderError, OSError, ValueError) as exc:
        raise ImportFormatError(f"cannot read bag {str(src)!r}: {exc}") from None
    try:
        conns = list(reader.connections)
        js_topics = sorted({c.topic for c in conns if c.msgtype == _JOINT_STATE})
        if topic is None:
            if _TOPICS["joint_states"] in js_topics:
                topic = _TOPICS["joint_states"]
            elif len(js_topics) == 1:
                topic = js_topics[0]
            else:
                raise ImportFormatError(
                    f"bag {str(src)!r}: "
                    + (
                        f"no {_JOINT_STATE} topic (topics: {sorted({c.topic for c in conns})})"
                        if not js_topics
                        else f"several {_JOINT_STATE} topics {js_topics}; pass topic="
                    )
                )
        elif topic not in js_topics:
            raise ImportFormatError(
                f"bag {str(src)!r} has no {_JOINT_STATE} topic {topic!r}; its JointState "
                f"topics: {js_topics}"
            )
        wanted = {topic} | {
            _TOPICS[k]
            for k in ("joint_command", "tool_pose", "nominal_pose", "commanded_pose", "offset")
            + ("belief", "trial")
        }
        use = [c for c in conns if c.topic in wanted]
        segments: list[_Segment] = []
        current = _Segment(None)
        for conn, stamp, raw in reader.messages(connections=use):
            msg = ts.deserialize_cdr(raw, conn.msgtype)
            if conn.topic == _TOPICS["trial"] and conn.msgtype == _STRING:
                if current.joint_states:
                    segments.append(current)
                try:
                    meta = json.loads(msg.data)
                except ValueError as exc:
                    raise ImportFormatError(
                        f"bag {str(src)!r}: a {_TOPICS['trial']} message is not JSON ({exc})"
                    ) from None
                if not isinstance(meta, dict):
                    raise ImportFormatError(
                        f"bag {str(src)!r}: a {_TOPICS['trial']} message is not a JSON object"
                    )
                current = _Segment(meta)
            elif conn.topic == topic:
                current.joint_states.append((_stamp_ns(msg, stamp), msg))
            else:
                current.extra.setdefault(conn.topic, {})[_stamp_ns(msg, stamp)] = msg
        if current.joint_states:
            segments.append(current)
    finally:
        reader.close()
    if not segments:
        raise ImportFormatError(f"bag {str(src)!r}: topic {topic!r} has no messages")
    return [_segment_record(seg, src, topic, joint_names, label, outcome) for seg in segments]


class _Segment:
    def __init__(self, meta: dict[str, Any] | None) -> None:
        self.meta = meta
        self.joint_states: list[tuple[int, Any]] = []
        self.extra: dict[str, dict[int, Any]] = {}


def _stamp_ns(msg: Any, receive_ns: int) -> int:
    header = getattr(msg, "header", None)
    if header is None:
        return int(receive_ns)
    ns = int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)
    return ns if ns > 0 else int(receive_ns)


def _pick_joints(
    names: Sequence[str], wanted: Sequence[str] | None, src: Path, topic: str
) -> list[int]:
    names = list(names)
    if wanted is None:
        if all(j in names for j in PR2_JOINT_NAMES):
            wanted = PR2_JOINT_NAMES
        else:
            return list(range(len(names)))
    missing = [j for j in wanted if j not in names]
    if missing:
        raise ImportFormatError(
            f"bag {str(src)!r}, topic {topic!r}: joints {missing} are not in the JointState "
            f"messages (names: {names})"
        )
    return [names.index(j) for j in wanted]


def _segment_record(
    seg: _Segment,
    src: Path,
    topic: str,
    joint_names: Sequence[str] | None,
    label: str | None,
    outcome: str | None,
) -> TrialRecord:
    meta = seg.meta or {}
    wanted = joint_names if joint_names is not None else meta.get("joint_names")
    cols_of: dict[tuple[str, ...], list[int]] = {}
    n = len(seg.joint_states)
    stamps = np.array([s for s, _ in seg.joint_states], dtype=np.int64)
    rows_q, rows_dq, rows_e = [], [], []
    for k, (_, msg) in enumerate(seg.joint_states):
        key = tuple(msg.name)
        cols = cols_of.get(key)
        if cols is None:
            cols = cols_of[key] = _pick_joints(key, wanted, src, topic)
        effort = np.asarray(msg.effort, dtype=np.float64)
        if len(effort) != len(key):
            raise ImportFormatError(
                f"bag {str(src)!r}, topic {topic!r}: JointState message {k} carries "
                f"{len(effort)} efforts for {len(key)} joints; edgecut needs the joint "
                "efforts (record them, e.g. the PR2's /joint_states)"
            )
        pos = np.asarray(msg.position, dtype=np.float64)
        vel = np.asarray(msg.velocity, dtype=np.float64)
        rows_e.append(effort[cols])
        rows_q.append(pos[cols] if len(pos) == len(key) else np.full(len(cols), np.nan))
        rows_dq.append(vel[cols] if len(vel) == len(key) else np.full(len(cols), np.nan))
    effort = np.array(rows_e, dtype=np.float64)
    nj = effort.shape[1]
    t = (stamps - stamps[0]).astype(np.float64) * 1e-9 + float(meta.get("t0", 0.0))

    def aligned(key: str, width: int, convert: Any) -> np.ndarray:
        msgs = seg.extra.get(_TOPICS[key], {})
        out = np.full((n, width), np.nan)
        for k, s in enumerate(stamps):
            msg = msgs.get(int(s))
            if msg is not None:
                out[k] = convert(msg)
        return out

    def pose(msg: Any) -> list[float]:
        p, o = msg.pose.position, msg.pose.orientation
        return [p.x, p.y, p.z, o.w, o.x, o.y, o.z]

    def command(msg: Any) -> np.ndarray:
        pos = np.asarray(msg.position, dtype=np.float64)
        cols = _pick_joints(tuple(msg.name), wanted, src, _TOPICS["joint_command"])
        return pos[cols] if len(pos) == len(msg.name) else np.full(nj, np.nan)

    ticks_meta = meta.get("snapshot_ticks")
    if ticks_meta is not None:
        ticks = np.asarray(ticks_meta, dtype=np.int64)
    else:
        ticks = equal_time_snapshot_ticks(t)
    kind = str(meta.get("outcome", "unknown" if outcome is None else outcome))
    return TrialRecord(
        seed=int(meta.get("seed", -1)),
        mode=str(meta.get("mode", "recorded")),
        controller=str(meta.get("controller", "recorded")),
        t=t,
        q=np.array(rows_q, dtype=np.float64),
        dq=np.array(rows_dq, dtype=np.float64),
        effort=effort,
        q_target=aligned("joint_command", nj, command),
        nominal=aligned("nominal_pose", 7, pose),
        commanded=aligned("commanded_pose", 7, pose),
        tool=aligned("tool_pose", 7, pose),
        offset=aligned("offset", 3, lambda m: [m.vector.x, m.vector.y, m.vector.z]),
        belief=aligned("belief", 1, lambda m: [m.data])[:, 0],
        snapshot_ticks=ticks,
        snapshots=_snapshots(effort, ticks),
        outcome=kind,
        outcome_time=_float_from_json(meta["outcome_time"])
        if "outcome_time" in meta
        else float(t[-1]),
        reason=str(meta.get("reason", f"imported from {src.name}")),
        label=str(meta.get("label", "" if label is None else label)),
        truth={},
        events=list(meta.get("events", [])),
        config_hash=str(meta.get("config_hash", "")),
    )


# --------------------------------------------------------------------------------------
# CSV
# --------------------------------------------------------------------------------------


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
