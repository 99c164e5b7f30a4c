"""Fuzzing every file reader: any bytes give a valid object or one typed edgecut error.

Each reader gets arbitrary byte strings and, far more often, mutations of a valid file:
truncated at a random point, bytes flipped, inserted or deleted, and (parsed, changed,
written back) a key deleted or a value replaced by one of another type. The property: the
reader returns a usable object or raises an :class:`~edgecut.exceptions.EdgecutError`
whose message names the file; never a KeyError, TypeError, UnicodeDecodeError, a JSON,
TOML, CSV, pyarrow or pydantic error.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import shutil
import tomllib
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from _factories import random_record
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from edgecut.config import Scenario, config_dir, load_scenario
from edgecut.dmp import DMP, CartesianDMP
from edgecut.exceptions import EdgecutError
from edgecut.medium import MediumClassifier, SnapshotDataset
from edgecut.sim.demonstrator import CSV_COLUMNS, Demonstration, load_demonstration_csv
from edgecut.store import TRIAL_META_KEY, CorruptTrialError, CorruptTrialWarning, TrialStore
from edgecut.trial import TrialRecord

# A deeper run: EDGECUT_FUZZ_EXAMPLES=5000 HYPOTHESIS_PROFILE=explore pytest this file.
FUZZ = settings(
    max_examples=int(os.environ.get("EDGECUT_FUZZ_EXAMPLES", "200")),
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)

# ------------------------------------------------------------------ generic byte mutations
PATHOLOGICAL = [
    b"",
    b"\x00" * 64,
    b"\xff\xfe\x00\x00",
    b"[" * 100_000,  # nesting deeper than a recursive parser's stack
    b"{" * 100_000,
    b'{"a": ' * 100_000,
    b"a = " + b"[" * 100_000,
    b"PAR1",
    b"PAR1\x00\x00\x00\x00PAR1",
]


@st.composite
def byte_mutation(draw: st.DrawFn, valid: bytes) -> bytes:
    """One or a few byte-level changes of ``valid``."""
    data = bytearray(valid)
    for _ in range(draw(st.integers(1, 3))):
        op = draw(st.sampled_from(["truncate", "flip", "insert", "delete", "duplicate"]))
        n = len(data)
        if op == "truncate":
            del data[draw(st.integers(0, n)) :]
        elif op == "flip" and n:
            for _ in range(draw(st.integers(1, 8))):
                i = draw(st.integers(0, n - 1))
                data[i] ^= draw(st.integers(1, 255))
        elif op == "insert":
            i = draw(st.integers(0, n))
            data[i:i] = draw(st.binary(min_size=1, max_size=16))
        elif op == "delete" and n:
            i = draw(st.integers(0, n - 1))
            del data[i : i + draw(st.integers(1, 64))]
        elif op == "duplicate" and n:
            i = draw(st.integers(0, n - 1))
            data[i:i] = data[i : i + draw(st.integers(1, 64))]
    return bytes(data)


def any_bytes(valid: bytes, *structured: st.SearchStrategy[bytes]) -> st.SearchStrategy[bytes]:
    """Random bytes, pathological inputs, byte mutations and the format's own mutations."""
    return st.one_of(
        st.binary(max_size=512),
        st.sampled_from(PATHOLOGICAL),
        byte_mutation(valid),
        *structured,
    )


# ------------------------------------------------------------------ structured mutations
def _scalars(*, toml: bool) -> st.SearchStrategy[Any]:
    text = st.text(alphabet=st.characters(blacklist_categories=("Cs",)), max_size=8)
    parts: list[st.SearchStrategy[Any]] = [
        st.booleans(),
        st.integers(),
        st.sampled_from([0, -1, 1, 2**31, 2**63, 10**400, -(10**400)]),
        st.floats(allow_nan=True, allow_infinity=True),
        text,
        st.sampled_from(["", "inf", "nan", "Infinity", "paper", "window", "7"]),
    ]
    if not toml:
        parts.append(st.none())
    return st.one_of(*parts)


def _values(*, toml: bool) -> st.SearchStrategy[Any]:
    """A value of any JSON (or TOML) type, to put where another type belongs."""
    scalar = _scalars(toml=toml)
    return st.one_of(
        scalar,
        st.lists(scalar, max_size=3),
        st.lists(st.lists(st.floats(-2.0, 2.0), max_size=3), max_size=3),
        st.dictionaries(st.text(max_size=4), scalar, max_size=3),
    )


def _paths(obj: Any, prefix: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    """Paths to the values in a parsed document (long lists: their first, second and last)."""
    out = [prefix]
    if isinstance(obj, dict):
        for key, value in obj.items():
            out += _paths(value, (*prefix, key))
    elif isinstance(obj, list):
        for i in sorted({0, 1, len(obj) - 1} & set(range(len(obj)))):
            out += _paths(obj[i], (*prefix, i))
    return out


@st.composite
def tree_mutation(draw: st.DrawFn, valid: Any, *, toml: bool = False) -> Any:
    """``valid`` (parsed JSON or TOML) with keys deleted and values replaced by other types."""
    doc = json.loads(json.dumps(valid))
    for _ in range(draw(st.integers(1, 3))):
        path = draw(st.sampled_from(_paths(doc)))
        if not path:
            if not toml:
                doc = draw(_values(toml=toml))
            continue
        parent = doc
        for step in path[:-1]:
            parent = parent[step]
        if draw(st.booleans()):
            del parent[path[-1]]
        else:
            parent[path[-1]] = draw(_values(toml=toml))
        if not isinstance(doc, (dict, list)):
            break
    return doc


def json_mutation(valid: bytes) -> st.SearchStrategy[bytes]:
    parsed = json.loads(valid)
    return tree_mutation(parsed).map(lambda d: json.dumps(d, allow_nan=True).encode())


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        return ("inf" if value > 0 else "-inf") if math.isinf(value) else repr(value)
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False)
    if isinstance(value, list):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    assert isinstance(value, dict)
    items = (f"{_toml_key(k)} = {_toml_value(v)}" for k, v in value.items())
    return "{" + ", ".join(items) + "}"


def _toml_key(key: Any) -> str:
    return json.dumps(str(key), ensure_ascii=False)


def toml_text(doc: Any) -> bytes:
    """A TOML document of ``doc`` (tables inline); a non-table top level is a bare value."""
    if not isinstance(doc, dict):
        return f"value = {_toml_value(doc)}\n".encode()
    lines = [f"{_toml_key(k)} = {_toml_value(v)}" for k, v in doc.items()]
    return ("\n".join(lines) + "\n").encode()


CELLS = st.one_of(
    st.sampled_from(["", "nan", "inf", "-inf", "1e400", "1e-400", "abc", "0x10", " 1 ", '"']),
    st.text(alphabet=st.characters(blacklist_categories=("Cs",)), max_size=6),
    st.floats().map(repr),
)


@st.composite
def csv_mutation(draw: st.DrawFn, valid: bytes) -> bytes:
    """The CSV with columns or rows deleted, duplicated or swapped and cells replaced."""
    rows = [list(r) for r in csv.reader(io.StringIO(valid.decode()))]
    for _ in range(draw(st.integers(1, 4))):
        op = draw(st.sampled_from(["cell", "header", "drop_col", "drop_row", "dup_row", "swap"]))
        if not rows:
            break
        i = draw(st.integers(0, len(rows) - 1))
        if op in ("cell", "header") and rows[i if op == "cell" else 0]:
            row = rows[i if op == "cell" else 0]
            row[draw(st.integers(0, len(row) - 1))] = draw(CELLS)
        elif op == "drop_col" and rows[0]:
            j = draw(st.integers(0, len(rows[0]) - 1))
            rows = [r[:j] + r[j + 1 :] for r in rows]
        elif op == "drop_row":
            del rows[i]
        elif op == "dup_row":
            rows.insert(i, list(rows[i]))
        elif op == "swap":
            k = draw(st.integers(0, len(rows) - 1))
            rows[i], rows[k] = rows[k], rows[i]
    out = io.StringIO()
    csv.writer(out, lineterminator="\n").writerows(rows)
    return out.getvalue().encode("utf-8", "surrogatepass")


# ------------------------------------------------------------------ the property
def check(read: Callable[[Path], Any], path: Path, data: bytes, *names: str) -> Any:
    """Write ``data`` to ``path`` and read it: an object, or an EdgecutError naming the file.

    ``names``: other names the message may give instead of the file's (a store's folder).
    """
    path.write_bytes(data)
    try:
        out = read(path)
    except EdgecutError as exc:
        event(type(exc).__name__)
        named = [n for n in (path.name, *names) if n in str(exc)]
        assert named, f"the error does not name the file: {type(exc).__name__}: {exc}"
        return None
    event("read")
    return out


# ------------------------------------------------------------------ valid files
def _demo_poses(n: int = 40) -> tuple[np.ndarray, np.ndarray]:
    t = np.linspace(0.0, 1.0, n)
    pos = np.column_stack([0.6 + 0.1 * t, 0.05 * np.sin(3 * t), -0.2 - 0.02 * t**2])
    half = 0.25 * t
    quat = np.column_stack([np.cos(half), 0.0 * t, np.sin(half), 0.0 * t])
    return t, np.column_stack([pos, quat])


@pytest.fixture(scope="module")
def scratch(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("fuzz")


@pytest.fixture(scope="module")
def cartesian_json(scratch: Path) -> bytes:
    t, poses = _demo_poses()
    path = scratch / "valid_cartesian.json"
    CartesianDMP(n_basis=6, scaling="robust", smoothing_window=7).fit(t, poses).save(path)
    return path.read_bytes()


@pytest.fixture(scope="module")
def dmp_json(scratch: Path) -> bytes:
    t, poses = _demo_poses()
    path = scratch / "valid_dmp.json"
    DMP(2, n_basis=5, scaling="none", smoothing_window=7).fit(t, poses[:, :2]).save(path)
    return path.read_bytes()


@pytest.fixture(scope="module", params=["paper", "window"])
def classifier_json(request: pytest.FixtureRequest, scratch: Path) -> bytes:
    rng = np.random.default_rng(0)
    n, t, j = 30, 24, 7
    labels = np.array(["peel" if i % 2 else "pulp" for i in range(n)])
    snaps = rng.normal(0.0, 1.0, (n, t, j)) + (labels == "peel")[:, None, None] * 0.8
    ds = SnapshotDataset(snaps, labels, np.arange(n))
    params = {"k": 2} if request.param == "window" else None
    clf = MediumClassifier(request.param, feature_params=params).fit_dataset(ds)
    return clf.save(scratch / f"valid_{request.param}.json").read_bytes()


@pytest.fixture(scope="module", params=["paper.toml", "harder_noisy.toml"])
def scenario_toml(request: pytest.FixtureRequest) -> bytes:
    return (config_dir() / request.param).read_bytes()


@pytest.fixture(scope="module")
def demo_csv() -> bytes:
    t, poses = _demo_poses(20)
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(CSV_COLUMNS)
    writer.writerows([[repr(float(v)) for v in (ti, *p)] for ti, p in zip(t, poses, strict=True)])
    return out.getvalue().encode()


def _record(seed: int, n: int = 25) -> TrialRecord:
    def draw(rng: np.random.Generator) -> dict[str, Any]:
        return {"medium": rng.integers(0, 3, n).astype(np.int8), "force": rng.random((n, 3))}

    return random_record(
        n, seed, truth=draw, events=[{"t": 0.1, "what": "x"}], config_hash="abc123"
    )


@pytest.fixture(scope="module")
def valid_store(scratch: Path) -> Path:
    root = scratch / "valid_store"
    store = TrialStore(root, config_hash="abc123", campaign={"seed": 0})
    for i in range(2):
        store.write(i, _record(i))
    return root


# ------------------------------------------------------------------ DMP JSON
@FUZZ
@given(data=st.data())
def test_fuzz_cartesian_dmp_json(data: st.DataObject, scratch: Path, cartesian_json: bytes) -> None:
    blob = data.draw(any_bytes(cartesian_json, json_mutation(cartesian_json)))
    model = check(CartesianDMP.load, scratch / "cartesian.json", blob)
    if model is not None:
        saved = model.to_dict()  # a model that saves and loads again, parameters unchanged
        assert CartesianDMP.from_dict(saved).to_dict()["params"] == saved["params"]


@FUZZ
@given(data=st.data())
def test_fuzz_dmp_json(data: st.DataObject, scratch: Path, dmp_json: bytes) -> None:
    blob = data.draw(any_bytes(dmp_json, json_mutation(dmp_json)))
    model = check(DMP.load, scratch / "dmp.json", blob)
    if model is not None:
        saved = model.to_dict()  # a model that saves and loads again, parameters unchanged
        assert DMP.from_dict(saved).to_dict()["params"] == saved["params"]


# ------------------------------------------------------------------ classifier JSON
@FUZZ
@given(data=st.data())
def test_fuzz_classifier_json(data: st.DataObject, scratch: Path, classifier_json: bytes) -> None:
    blob = data.draw(any_bytes(classifier_json, json_mutation(classifier_json)))
    model = check(MediumClassifier.load, scratch / "classifier.json", blob)
    if model is not None:  # usable: a probability, or a typed error (an overflowing model)
        effort = np.zeros(model.feature_map_.window * model.n_joints_)
        try:
            p = model.proba_one(effort, model.time_range_[0])
        except EdgecutError:
            return
        assert 0.0 <= p <= 1.0 or math.isnan(p)


# ------------------------------------------------------------------ scenario TOML
def toml_mutation(valid: bytes) -> st.SearchStrategy[bytes]:
    return tree_mutation(tomllib.loads(valid.decode()), toml=True).map(toml_text)


@FUZZ
@given(data=st.data())
def test_fuzz_scenario_toml(data: st.DataObject, scratch: Path, scenario_toml: bytes) -> None:
    blob = data.draw(any_bytes(scenario_toml, toml_mutation(scenario_toml)))
    scenario = check(load_scenario, scratch / "scenario.toml", blob)
    assert scenario is None or isinstance(scenario, Scenario)


def test_the_toml_writer_round_trips_the_shipped_scenarios() -> None:
    for path in sorted(config_dir().glob("*.toml")):
        doc = tomllib.loads(path.read_text())
        assert tomllib.loads(toml_text(doc).decode()) == doc


# ------------------------------------------------------------------ demonstration CSV
@FUZZ
@given(data=st.data())
def test_fuzz_demonstration_csv(data: st.DataObject, scratch: Path, demo_csv: bytes) -> None:
    blob = data.draw(any_bytes(demo_csv, csv_mutation(demo_csv)))
    demo = check(load_demonstration_csv, scratch / "demo.csv", blob)
    if demo is not None:
        assert isinstance(demo, Demonstration)
        assert demo.poses.shape == (len(demo.t), 7) and np.all(np.isfinite(demo.poses))
        assert np.all(np.diff(demo.t) > 0)


# ------------------------------------------------------------------ recording CSV
@pytest.fixture(scope="module")
def recording_csv() -> bytes:
    rng = np.random.default_rng(3)
    header = ["t", *[f"q{j}" for j in range(7)], *[f"effort{j}" for j in range(7)], "label"]
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(header)
    for k in range(30):
        values = [0.01 * k, *rng.standard_normal(14)]
        writer.writerow([*(repr(float(v)) for v in values), "peel"])
    return out.getvalue().encode()


@FUZZ
@given(data=st.data())
def test_fuzz_recording_csv(data: st.DataObject, scratch: Path, recording_csv: bytes) -> None:
    from edgecut.store import import_csv

    blob = data.draw(any_bytes(recording_csv, csv_mutation(recording_csv)))
    records = check(import_csv, scratch / "recording.csv", blob)
    for rec in records or []:
        assert isinstance(rec, TrialRecord) and rec.label in ("peel", "pulp")
        assert np.all(np.isfinite(rec.effort)) and np.all(np.diff(rec.t) > 0)


# ------------------------------------------------------------------ the store
def read_whole_store(root: Path) -> list[int]:
    """Everything a reader of a store does: open read-only, check, list, read each trial.

    Returns:
        The indices of the trials that read.
    """
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", CorruptTrialWarning)
        store = TrialStore(root, mode="r")
        assert all(isinstance(name, str) for name in store.joint_names)
        assert store.config_hash is None or isinstance(store.config_hash, str)
        store.bind("abc123", {"seed": 0})
        infos = store.episodes()
        summary = store.summary()
        assert summary.n_trials == len(infos) == len(store.indices())
        read: list[int] = []
        for index in store.indices():
            try:
                record = store.read(index)
            except CorruptTrialError:
                event("a trial is refused when read")
                continue
            n = len(record.t)
            assert n >= 1 and record.t.ndim == 1
            for name in ("q", "dq", "effort", "q_target", "tool", "offset", "belief"):
                arr = getattr(record, name)
                assert arr.dtype.kind in "fiub" and arr.shape[0] == n and arr.ndim <= 2
            assert record.snapshots.shape[0] == len(record.snapshot_ticks)
            assert all(v.shape[0] == n for v in record.truth.values())
            read.append(index)
    return read


def _meta_mutation(table: pa.Table) -> st.SearchStrategy[pa.Table]:
    meta = json.loads(table.schema.metadata[TRIAL_META_KEY])
    return tree_mutation(meta).map(
        lambda m: table.replace_schema_metadata(
            {TRIAL_META_KEY: json.dumps(m, allow_nan=True).encode()}
        )
    )


@st.composite
def _column_mutation(draw: st.DrawFn, table: pa.Table) -> pa.Table:
    i = draw(st.integers(0, table.num_columns - 1))
    name = table.column_names[i]
    op = draw(st.sampled_from(["drop", "strings", "ints", "nulls", "rename", "ragged"]))
    if op == "drop":
        return table.remove_column(i)
    if op == "rename":
        return table.rename_columns([*table.column_names[:i], "x", *table.column_names[i + 1 :]])
    n = table.num_rows
    if op == "strings":
        col = pa.array([str(j) for j in range(n)])
    elif op == "ints":
        col = pa.array(np.arange(n, dtype=np.int64) * draw(st.sampled_from([1, -1, 2**40])))
    elif op == "nulls":
        col = pa.nulls(n, type=table.schema.field(i).type)
    else:
        col = pa.array([[0.0] * (j % 3) for j in range(n)])
    return table.set_column(i, name, col)


def _table_bytes(table: pa.Table) -> bytes:
    sink = pa.BufferOutputStream()
    pq.write_table(table, sink, compression="zstd")
    return bytes(sink.getvalue().to_pybytes())


def parquet_mutation(valid: bytes) -> st.SearchStrategy[bytes]:
    table = pq.read_table(pa.BufferReader(valid))
    other_meta = st.binary(max_size=64).map(
        lambda b: table.replace_schema_metadata({TRIAL_META_KEY: b})
    )
    return st.one_of(_meta_mutation(table), _column_mutation(table), other_meta).map(_table_bytes)


# meta/info.json (and meta/episodes) are derived from the data files: a store never reads
# them, so any bytes there must leave every trial readable.
FUZZED_STORE_FILES = [
    "data/chunk-000/episode_000001.parquet",
    "meta/edgecut.json",
    "meta/info.json",
]


@FUZZ
@given(data=st.data())
@pytest.mark.parametrize("name", FUZZED_STORE_FILES)
def test_fuzz_store_files(data: st.DataObject, name: str, scratch: Path, valid_store: Path) -> None:
    valid = (valid_store / name).read_bytes()
    structured = parquet_mutation(valid) if name.endswith(".parquet") else json_mutation(valid)
    blob = data.draw(any_bytes(valid, structured))
    root = scratch / "store"
    shutil.rmtree(root, ignore_errors=True)
    shutil.copytree(valid_store, root)

    def read(path: Path) -> list[int]:
        indices = read_whole_store(root)
        if name.endswith(".parquet"):
            event("the fuzzed trial reads" if 1 in indices else "the fuzzed trial is refused")
        return indices

    indices = check(read, root / name, blob, str(root))
    if name == "meta/info.json":
        assert indices == [0, 1], "a derived file never stops a store from reading"


def test_the_valid_store_reads_whole(valid_store: Path) -> None:
    read_whole_store(valid_store)
    assert TrialStore(valid_store, mode="r").indices() == [0, 1]
