"""Imports validate what they take and refuse a recording the store already holds."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from _factories import random_record
from hypothesis import given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from edgecut.cli import app
from edgecut.exceptions import InvalidValueError
from edgecut.robot import PR2_JOINT_NAMES
from edgecut.store import (
    Duplicate,
    ImportFormatError,
    TrialStore,
    add_recordings,
    assign_seeds,
    export_rosbag,
    find_duplicates,
    import_csv,
    import_rosbag,
    recording_hash,
)
from edgecut.trial import TrialRecord

RUNNER = CliRunner()
NUMBERED = ["t", *[f"q{j}" for j in range(7)], *[f"effort{j}" for j in range(7)]]


# ---------------------------------------------------------------------- helpers
def csv_text(header: list[str], rows: list[list[Any]]) -> str:
    return "\n".join(",".join(str(v) for v in row) for row in [header, *rows]) + "\n"


def write(path: Path, text: str) -> Path:
    path.write_text(text, encoding="utf-8")
    return path


def good_rows(n: int = 6, *, seed: int = 0, t0: float = 0.0) -> list[list[Any]]:
    """Rows of NUMBERED: t, seven positions, seven efforts (shortest reprs)."""
    rng = np.random.default_rng(seed)
    return [
        [
            repr(t0 + 0.01 * k),
            *map(repr, rng.standard_normal(7).tolist()),
            *map(repr, rng.standard_normal(7).tolist()),
        ]
        for k in range(n)
    ]


def good_csv(path: Path, *, label: str | None = "peel", seed: int = 0) -> Path:
    header = NUMBERED + (["label"] if label is not None else [])
    rows = [r + ([label] if label is not None else []) for r in good_rows(seed=seed)]
    return write(path, csv_text(header, rows))


def synthetic(n: int = 30, seed: int = 0, label: str = "pulp") -> TrialRecord:
    """A record of random numbers, as a simulated trial would carry (seed >= 0)."""
    return random_record(n, seed, label=label)


def write_joint_bag(
    path: Path,
    q: np.ndarray,
    effort: np.ndarray,
    t_ns: np.ndarray,
    names: list[str] | None = None,
) -> Path:
    """A bag as a robot records it: JointState only, absolute stamps, no metadata."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_HUMBLE)
    js = ts.types["sensor_msgs/msg/JointState"]
    header = ts.types["std_msgs/msg/Header"]
    stamp = ts.types["builtin_interfaces/msg/Time"]
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        conn = writer.add_connection("/joint_states", js.__msgtype__, typestore=ts)
        for k, ns in enumerate(t_ns):
            sec, nsec = divmod(int(ns), 10**9)
            msg = js(
                header=header(stamp=stamp(sec=sec, nanosec=nsec), frame_id=""),
                name=list(PR2_JOINT_NAMES if names is None else names),
                position=q[k],
                velocity=np.zeros(0),
                effort=effort[k],
            )
            writer.write(conn, 1_000 + k, ts.serialize_cdr(msg, js.__msgtype__))
    return path


def robot_bag(path: Path, n: int = 8, **change: Any) -> Path:
    """A raw robot bag of ``n`` messages at 100 Hz; ``change`` overrides q, effort or t_ns."""
    rng = np.random.default_rng(1)
    arrays = {
        "q": rng.standard_normal((n, 7)),
        "effort": rng.standard_normal((n, 7)),
        "t_ns": 1_700_000_000 * 10**9 + np.arange(n) * 10**7,
    }
    for key, fn in change.items():
        arrays[key] = fn(arrays[key])
    return write_joint_bag(path, arrays["q"], arrays["effort"], arrays["t_ns"])


def tree(root: Path) -> dict[str, bytes]:
    return {
        str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()
    }


def cli(*args: str | Path) -> Any:
    return RUNNER.invoke(app, ["import", *map(str, args)])


def assert_one_line_error(result: Any, *needles: str) -> str:
    assert result.exit_code == 2, result.output
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith("edgecut: error: "), lines[0]
    assert "Traceback" not in result.output
    for needle in needles:
        assert needle in lines[0], (needle, lines[0])
    return lines[0]


def with_cell(rows: list[list[Any]], row: int, col: int, value: str) -> list[list[Any]]:
    out = [list(r) for r in rows]
    out[row][col] = value
    return out


# ---------------------------------------------------------------------- CSV values
@pytest.mark.parametrize(
    ("column", "value"),
    [
        ("effort2", "nan"),
        ("effort0", "NaN"),
        ("effort6", "inf"),
        ("q3", "-inf"),
        ("q0", "nan"),
        ("t", "nan"),
        ("t", "inf"),
        ("dq1", "nan"),
    ],
    ids=lambda v: str(v),
)
def test_a_non_finite_csv_value_is_refused_by_line_and_column(
    tmp_path: Path, column: str, value: str
) -> None:
    header = [*NUMBERED, *[f"dq{j}" for j in range(7)], "label"]
    rows = [r + ["0.0"] * 7 + ["peel"] for r in good_rows()]
    rows = with_cell(rows, 2, header.index(column), value)  # data row 3 is line 4
    path = write(tmp_path / "rec.csv", csv_text(header, rows))
    with pytest.raises(
        ImportFormatError,
        match=rf"rec\.csv'.*line 4, column '{column}': '{value}' is not finite",
    ):
        import_csv(path)


def test_non_monotonic_time_is_refused_with_both_times(tmp_path: Path) -> None:
    rows = good_rows()
    rows = with_cell(rows, 3, 0, "0.005")  # line 5: t goes 0.02 -> 0.005
    path = write(tmp_path / "back.csv", csv_text(NUMBERED, rows))
    with pytest.raises(
        ImportFormatError,
        match=r"back\.csv', line 5: t must increase within a trial; got 0\.02 \(line 4\) then "
        r"0\.005",
    ):
        import_csv(path, label="peel")


def test_a_repeated_time_is_refused(tmp_path: Path) -> None:
    rows = with_cell(good_rows(), 1, 0, "0.0")
    path = write(tmp_path / "same.csv", csv_text(NUMBERED, rows))
    with pytest.raises(ImportFormatError, match=r"line 3: t must increase.*got 0\.0 \(line 2\)"):
        import_csv(path, label="peel")


def test_an_empty_csv_and_a_csv_without_rows_are_refused(tmp_path: Path) -> None:
    with pytest.raises(ImportFormatError, match=r"empty\.csv' is empty; expected a header"):
        import_csv(write(tmp_path / "empty.csv", ""), label="peel")
    with pytest.raises(ImportFormatError, match=r"head\.csv' has a header but no rows"):
        import_csv(write(tmp_path / "head.csv", csv_text(NUMBERED, [])), label="peel")
    with pytest.raises(ImportFormatError, match=r"blank\.csv' has a header but no rows"):
        import_csv(write(tmp_path / "blank.csv", csv_text(NUMBERED, []) + "\n\n"), label="peel")


@pytest.mark.parametrize("cut", [-1, 1], ids=["short-row", "long-row"])
def test_a_row_with_the_wrong_number_of_fields_is_refused(tmp_path: Path, cut: int) -> None:
    rows = good_rows()
    rows[1] = rows[1][:cut] if cut < 0 else [*rows[1], "0.0"]
    path = write(tmp_path / "cols.csv", csv_text(NUMBERED, rows))
    n = len(NUMBERED) + cut
    with pytest.raises(
        ImportFormatError, match=rf"cols\.csv', line 3: {n} fields; the header has 15"
    ):
        import_csv(path, label="peel")


def test_joint_columns_must_agree(tmp_path: Path) -> None:
    rows = [r + ["0.0"] for r in good_rows()]
    extra = write(tmp_path / "e7.csv", csv_text([*NUMBERED, "effort7"], rows))
    with pytest.raises(
        ImportFormatError, match=r"7 position columns q0\.\.q6 but also \['effort7'\]"
    ):
        import_csv(extra, label="peel")
    partial = write(tmp_path / "dq.csv", csv_text([*NUMBERED, "dq0"], rows))
    with pytest.raises(ImportFormatError, match=r"velocity columns \['dq0'\] but lacks \['dq1'"):
        import_csv(partial, label="peel")
    twice = write(tmp_path / "2.csv", csv_text([*NUMBERED, "q0"], rows))
    with pytest.raises(ImportFormatError, match=r"header repeats columns \['q0'\]"):
        import_csv(twice, label="peel")
    with pytest.raises(InvalidValueError, match=r"joint_names must name at least one joint"):
        import_csv(twice, [], label="peel")


def test_a_file_that_is_not_utf8_text_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "bin.csv"
    path.write_bytes(b"t,q0\xff\xfe\n")
    with pytest.raises(ImportFormatError, match=r"cannot read CSV .*bin\.csv'.*not UTF-8"):
        import_csv(path, label="peel")


# ---------------------------------------------------------------------- CSV labels
def test_a_csv_without_a_label_needs_one(tmp_path: Path) -> None:
    path = good_csv(tmp_path / "nolabel.csv", label=None)
    with pytest.raises(
        ImportFormatError, match=r"nolabel\.csv' has no label .*pass --label peel or --label pulp"
    ):
        import_csv(path)
    empty = good_csv(tmp_path / "emptylabel.csv", label="")
    with pytest.raises(ImportFormatError, match=r"emptylabel\.csv' has no label"):
        import_csv(empty)


def test_the_label_given_applies_to_a_csv_without_one(tmp_path: Path) -> None:
    (rec,) = import_csv(good_csv(tmp_path / "a.csv", label=None), label="pulp")
    assert rec.label == "pulp"
    (rec,) = import_csv(good_csv(tmp_path / "b.csv", label=""), label="peel")
    assert rec.label == "peel"
    (rec,) = import_csv(good_csv(tmp_path / "c.csv", label="peel"), label="peel")
    assert rec.label == "peel", "agreeing labels are no conflict"
    (rec,) = import_csv(good_csv(tmp_path / "d.csv", label="pulp"))
    assert rec.label == "pulp"


def test_a_label_conflict_names_both(tmp_path: Path) -> None:
    path = good_csv(tmp_path / "peel.csv", label="peel")
    with pytest.raises(
        ImportFormatError,
        match=r"peel\.csv'.*label in its 'label' column is 'peel' but --label is 'pulp'",
    ):
        import_csv(path, label="pulp")


def test_an_unknown_label_is_refused(tmp_path: Path) -> None:
    path = good_csv(tmp_path / "odd.csv", label="Peel")
    with pytest.raises(ImportFormatError, match=r"is 'Peel'; expected 'peel' or 'pulp'"):
        import_csv(path)
    with pytest.raises(InvalidValueError, match=r"label must be 'peel', 'pulp' or None.*'skin'"):
        import_csv(path, label="skin")


def test_several_trials_of_one_csv_are_named_by_their_trial_key(tmp_path: Path) -> None:
    rows = [["a", *r, "peel"] for r in good_rows(seed=1)] + [
        ["b", *r, ""] for r in good_rows(seed=2)
    ]
    path = write(tmp_path / "two.csv", csv_text(["trial", *NUMBERED, "label"], rows))
    with pytest.raises(
        ImportFormatError, match=r"two\.csv', trial 'b' \(from line 8\) has no label"
    ):
        import_csv(path)
    a, b = import_csv(path, label="peel")
    assert (a.label, b.label) == ("peel", "peel")


# ---------------------------------------------------------------------- bags
def test_a_bag_with_a_nan_effort_is_refused(tmp_path: Path) -> None:
    def nan(effort: np.ndarray) -> np.ndarray:
        effort = effort.copy()
        effort[3, PR2_JOINT_NAMES.index("r_elbow_flex_joint")] = np.nan
        return effort

    bag = robot_bag(tmp_path / "nan", effort=nan)
    with pytest.raises(
        ImportFormatError,
        match=r"nan'.*'/joint_states'.*message 3, joint 'r_elbow_flex_joint': effort nan; "
        r"expected a finite number",
    ):
        import_rosbag(bag, label="peel")


def test_a_bag_with_an_infinite_position_is_refused(tmp_path: Path) -> None:
    def inf(q: np.ndarray) -> np.ndarray:
        q = q.copy()
        q[5, 0] = np.inf
        return q

    bag = robot_bag(tmp_path / "inf", q=inf)
    with pytest.raises(
        ImportFormatError, match=r"message 5, joint 'r_shoulder_pan_joint': position inf"
    ):
        import_rosbag(bag, label="peel")


def test_a_bag_without_positions_is_not_recorded_not_refused(tmp_path: Path) -> None:
    bag = robot_bag(tmp_path / "noq", q=lambda q: np.full_like(q, np.nan))
    (rec,) = import_rosbag(bag, label="pulp")
    assert np.isnan(rec.q).all() and np.isfinite(rec.effort).all()


@pytest.mark.parametrize("step", [0, -1], ids=["repeated", "backwards"])
def test_bag_stamps_must_increase(tmp_path: Path, step: int) -> None:
    def bad(t: np.ndarray) -> np.ndarray:
        t = t.copy()
        t[4] = t[3] + step * 10**6
        return t

    bag = robot_bag(tmp_path / "time", t_ns=bad)
    with pytest.raises(
        ImportFormatError,
        match=r"time'.*stamps must increase; JointState message 4 is stamped "
        rf"1700000000\.0{29 if step else 30}000000 s, not after message 3 at "
        r"1700000000\.030000000 s",
    ):
        import_rosbag(bag, label="peel")


def test_bag_labels_are_checked(tmp_path: Path) -> None:
    raw = robot_bag(tmp_path / "raw")
    with pytest.raises(ImportFormatError, match=r"raw' has no label .*pass --label"):
        import_rosbag(raw)
    with pytest.raises(InvalidValueError, match=r"label must be 'peel', 'pulp'.*'air'"):
        import_rosbag(raw, label="air")
    (rec,) = import_rosbag(raw, label="pulp")
    assert rec.label == "pulp"
    bag = export_rosbag([synthetic(label="peel")], tmp_path / "ours")
    with pytest.raises(
        ImportFormatError,
        match=r"label in its /edgecut/trial metadata is 'peel' but --label is 'pulp'",
    ):
        import_rosbag(bag, label="pulp")
    (back,) = import_rosbag(bag, label="peel")
    assert back.label == "peel"


# ---------------------------------------------------------------------- duplicates
def test_find_duplicates_in_the_store_and_within_the_records(tmp_path: Path) -> None:
    a, b, c = synthetic(seed=1), synthetic(seed=2), synthetic(seed=3)
    store = TrialStore(tmp_path / "s")
    store.write(4, a)
    store.write(7, b)
    again = [dataclasses.replace(b, seed=99), c, dataclasses.replace(c, seed=-1), a]
    dups = find_duplicates(store, again)
    assert dups == [(0, 7), (2, -2), (3, 4)]
    assert dups[1] == Duplicate(position=2, trial=-2) and not dups[1].in_store
    assert dups[1].earlier == 1 and dups[0].in_store
    assert find_duplicates(None, again) == [(2, -2)]
    assert find_duplicates(store, [synthetic(seed=5)]) == []


def test_a_duplicate_within_one_bag_is_found(tmp_path: Path) -> None:
    rec = synthetic(seed=4, label="peel")
    bag = export_rosbag([rec, dataclasses.replace(rec, seed=8)], tmp_path / "twice")
    recs = import_rosbag(bag)
    assert find_duplicates(None, recs) == [(1, -1)]
    with pytest.raises(
        ImportFormatError,
        match=r"trial 1 of .*twice' \(trials 0\.\.1\) duplicates trial 0 of the same",
    ):
        add_recordings(tmp_path / "s", recs, source=bag)
    assert not (tmp_path / "s").exists()


def test_a_duplicate_within_one_csv_is_found(tmp_path: Path) -> None:
    rows = [[key, *r, "pulp"] for key in ("x", "y") for r in good_rows(seed=3)]
    path = write(tmp_path / "dup.csv", csv_text(["trial", *NUMBERED, "label"], rows))
    recs = import_csv(path)
    assert len(recs) == 2 and find_duplicates(None, recs) == [(1, -1)]
    result = cli(path, tmp_path / "s")
    assert_one_line_error(
        result, "dup.csv", "duplicates trial 0 of the same file", "--allow-duplicate"
    )
    assert not (tmp_path / "s").exists()


def test_importing_the_same_recording_twice_is_refused(tmp_path: Path) -> None:
    path = good_csv(tmp_path / "rec.csv")
    store = tmp_path / "store"
    first = cli(path, store)
    assert first.exit_code == 0, first.output
    before = tree(store)
    again = cli(path, store)
    assert_one_line_error(again, "rec.csv", "duplicates trial 0 of store", str(store))
    assert tree(store) == before, "a refused import changes nothing"
    assert len(TrialStore(store, mode="r")) == 1


def test_importing_the_same_bag_twice_is_refused_and_allowed_on_request(tmp_path: Path) -> None:
    bag = robot_bag(tmp_path / "run1")
    store = tmp_path / "store"
    assert cli(bag, store, "--label", "peel").exit_code == 0
    assert_one_line_error(cli(bag, store, "--label", "peel"), "run1", "duplicates trial 0")
    ok = cli(bag, store, "--label", "peel", "--allow-duplicate")
    assert ok.exit_code == 0, ok.output
    eps = TrialStore(store, mode="r").episodes()
    assert [e.index for e in eps] == [0, 1]
    assert [e.seed for e in eps] == [0, 1], "the two copies get seeds of their own"


def test_imported_seeds_are_unique_in_the_store(tmp_path: Path) -> None:
    store = tmp_path / "store"
    sim = [synthetic(seed=1), synthetic(seed=5)]
    assert add_recordings(store, sim, source="sim") == [0, 1]
    bag = export_rosbag([synthetic(seed=5, label="peel"), synthetic(seed=9)], tmp_path / "b")
    assert add_recordings(store, import_rosbag(bag), source=bag) == [2, 3]
    assert add_recordings(store, import_csv(good_csv(tmp_path / "c.csv")), source="c") == [4]
    seeds = [e.seed for e in TrialStore(store, mode="r").episodes()]
    assert seeds == [1, 5, 2, 9, 4], "own seeds kept when free; else the store index"


def test_assign_seeds_rule() -> None:
    recs = [dataclasses.replace(synthetic(), seed=s) for s in (-1, 3, 3, 10, -1)]
    out = assign_seeds([0, 10, 5], recs, [5, 6, 7, 8, 9])
    assert [r.seed for r in out] == [6, 3, 7, 8, 9]
    assert out[1] is recs[1], "a record whose seed is kept is not copied"
    assert recs[0].seed == -1, "the records given are not changed"
    with pytest.raises(InvalidValueError, match=r"one store index per record \(5\); got 1"):
        assign_seeds([], recs, [0])


@settings(max_examples=25, deadline=None)
@given(
    seed=st.integers(-1, 2**63 - 1),
    index=st.integers(0, 50),
    where=st.tuples(st.integers(0, 9), st.integers(0, 6)),
    value=st.floats(allow_nan=False, allow_infinity=False),
)
def test_the_hash_ignores_seed_and_index_and_sees_every_effort(
    tmp_path_factory: pytest.TempPathFactory,
    seed: int,
    index: int,
    where: tuple[int, int],
    value: float,
) -> None:
    rec = synthetic(n=10, seed=3)
    digest = recording_hash(rec)
    assert len(digest) == 64 and int(digest, 16) >= 0
    other = dataclasses.replace(rec, seed=seed, reason="x", outcome="unknown", events=[{}])
    assert recording_hash(other) == digest
    store = TrialStore(tmp_path_factory.mktemp("h"))
    store.write(index, other)
    assert recording_hash(store.read(index)) == digest, "a stored trial hashes as written"
    effort = rec.effort.copy()
    effort[where] = value
    changed = dataclasses.replace(rec, effort=effort)
    same_bits = np.float64(value).tobytes() == rec.effort[where].tobytes()
    assert (recording_hash(changed) == digest) == same_bits
    assert recording_hash(dataclasses.replace(rec, label="peel")) != digest


def test_the_hash_sees_shapes_and_dtypes() -> None:
    rec = synthetic(n=10)
    digest = recording_hash(rec)
    flat = dataclasses.replace(rec, effort=rec.effort.reshape(7, 10))
    single = dataclasses.replace(rec, t=rec.t.astype(np.float32))
    assert recording_hash(flat) != digest and recording_hash(single) != digest
    swapped = dataclasses.replace(rec, q=rec.dq, dq=rec.q)
    assert recording_hash(swapped) != digest


# ---------------------------------------------------------------------- the command
def test_the_cli_imports_a_labelled_csv(tmp_path: Path) -> None:
    result = cli(good_csv(tmp_path / "rec.csv", label=None), tmp_path / "s", "--label", "pulp")
    assert result.exit_code == 0, result.output
    assert "imported 1 trial(s)" in result.stdout
    (ep,) = TrialStore(tmp_path / "s", mode="r").episodes()
    assert (ep.label, ep.seed, ep.mode) == ("pulp", 0, "recorded")


@pytest.mark.parametrize(
    ("case", "needles"),
    [
        ("nan", ["rec.csv", "line 3, column 'effort1'", "not finite"]),
        ("no-label", ["rec.csv", "has no label", "--label"]),
        ("bad-label", ["--label must be 'peel' or 'pulp'", "'skin'"]),
        ("conflict", ["'peel' but --label is 'pulp'"]),
        ("backwards", ["line 4: t must increase"]),
        ("empty", ["rec.csv", "is empty"]),
        ("joints", ["has 2 joints", "would have 7"]),
        ("bag-nan", ["bag.mcap", "effort nan"]),
        ("store-is-file", ["is a file"]),
    ],
)
def test_a_refused_import_is_one_line_and_creates_no_store(
    tmp_path: Path, case: str, needles: list[str]
) -> None:
    store = tmp_path / "new" / "store"
    rows = good_rows()
    label: list[str] = ["--label", "pulp"]
    if case == "nan":
        path = write(tmp_path / "rec.csv", csv_text(NUMBERED, with_cell(rows, 1, 9, "nan")))
    elif case == "no-label":
        path, label = good_csv(tmp_path / "rec.csv", label=None), []
    elif case == "bad-label":
        path, label = tmp_path / "never-read.csv", ["--label", "skin"]
    elif case == "conflict":
        path = good_csv(tmp_path / "rec.csv", label="peel")
    elif case == "backwards":
        path = write(tmp_path / "rec.csv", csv_text(NUMBERED, with_cell(rows, 2, 0, "0.0")))
    elif case == "empty":
        path = write(tmp_path / "rec.csv", "")
    elif case == "joints":
        path = write(tmp_path / "rec.csv", "t,q0,q1,effort0,effort1\n0,1,2,3,4\n0.1,1,2,3,4\n")
    elif case == "bag-nan":
        bag = robot_bag(tmp_path / "bag", effort=lambda e: np.full_like(e, np.nan))
        (path,) = bag.glob("*.mcap")
    else:
        path = good_csv(tmp_path / "rec.csv", label="pulp")
        store.parent.mkdir()
        store.write_text("not a store")
    before = tree(tmp_path)
    result = cli(path, store, *label)
    assert_one_line_error(result, *needles)
    assert tree(tmp_path) == before, "nothing is created or changed"
    assert case == "store-is-file" or not store.parent.exists()


def test_a_folder_that_is_not_a_store_is_refused_before_writing(tmp_path: Path) -> None:
    other = tmp_path / "other"
    other.mkdir()
    (other / "notes.txt").write_text("mine")
    result = cli(good_csv(tmp_path / "rec.csv"), other)
    assert_one_line_error(result, "is not empty and has no meta/edgecut.json")
    assert sorted(p.name for p in other.iterdir()) == ["notes.txt"]


def test_imported_recordings_train_a_classifier(tmp_path: Path) -> None:
    store = tmp_path / "s"
    for k, label in enumerate(["peel", "pulp", "peel", "pulp"]):
        path = good_csv(tmp_path / f"r{k}.csv", label=None, seed=k)
        assert cli(path, store, "--label", label).exit_code == 0
    result = RUNNER.invoke(app, ["train", str(store), "--out", str(tmp_path / "clf.json")])
    assert result.exit_code == 0, result.output
    assert "trained on 4 trials" in result.stdout
