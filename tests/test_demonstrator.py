"""Demonstrations: the scripted scoop on the nominal fruit, and the CSV loader."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest

from edgecut.config import Scenario
from edgecut.exceptions import InvalidValueError, ShapeError
from edgecut.robot import Pose
from edgecut.robot.knife import PARING_KNIFE
from edgecut.sim import FruitSampler, load_demonstration_csv, scripted_demonstration
from edgecut.sim.demonstrator import CSV_COLUMNS, MIN_DEMO_ROWS, Demonstration
from edgecut.sim.fruit import PULP

SCENARIO = Scenario.default()
FRUIT = FruitSampler.from_scenario(SCENARIO).nominal()
CFG = SCENARIO.demonstration
DEMO = scripted_demonstration(FRUIT, SCENARIO.fruit, CFG)
STILL = scripted_demonstration(FRUIT, SCENARIO.fruit, CFG.model_copy(update={"tremor_std": 0.0}))


def test_shape_and_rate() -> None:
    n = int(round(CFG.duration * CFG.rate)) + 1
    assert DEMO.t.shape == (n,)
    assert DEMO.poses.shape == (n, 7)
    assert DEMO.edge is not None and DEMO.edge.shape == (n, 3)
    assert DEMO.t[0] == 0.0 and DEMO.t[-1] == pytest.approx(CFG.duration)
    np.testing.assert_allclose(np.diff(DEMO.t), 1.0 / CFG.rate, rtol=1e-9)
    assert CFG.rate == 100.0  # the paper's 100 Hz recording


def test_quaternions_are_unit_and_sign_continuous() -> None:
    quat = DEMO.poses[:, 3:]
    np.testing.assert_allclose(np.linalg.norm(quat, axis=1), 1.0, atol=1e-12)
    assert np.all(np.sum(quat[1:] * quat[:-1], axis=1) > 0.0)


def test_arrays_are_read_only() -> None:
    for arr in (DEMO.t, DEMO.poses, DEMO.edge):
        assert arr is not None
        with pytest.raises(ValueError, match="read-only"):
            arr[0] = 0.0


def test_edge_is_the_tool_pose_moved_to_the_middle_of_the_edge() -> None:
    assert DEMO.edge is not None
    for i in (0, len(DEMO.t) // 2, len(DEMO.t) - 1):
        pose = Pose.from_array(DEMO.poses[i])
        edge = pose.position + pose.matrix @ PARING_KNIFE.edge_mid_in_tool
        np.testing.assert_allclose(edge, DEMO.edge[i], atol=1e-12)


def end_points(edge: np.ndarray, poses: np.ndarray) -> np.ndarray:
    """Both ends of the edge in the segment (the chord there), for every sample."""
    out = []
    for mid, pose_row in zip(edge, poses, strict=True):
        axis = Pose.from_array(pose_row).matrix[:, 0]
        half = 0.5 * min(FRUIT.edge_length(mid), PARING_KNIFE.blade_length)
        out += [mid + half * axis, mid - half * axis]
    return np.array(out)


def test_starts_at_the_rim_inside_the_pulp() -> None:
    assert STILL.edge is not None and DEMO.edge is not None
    start = STILL.edge[0]
    np.testing.assert_allclose(
        start,
        FRUIT.rim_point(SCENARIO.fruit.insertion_depth, CFG.margin, PARING_KNIFE.blade_length),
        atol=1e-12,
    )
    medium, depth = FRUIT.locate(end_points(DEMO.edge[:1], DEMO.poses[:1]))
    assert np.all(medium == PULP)
    np.testing.assert_allclose(depth, -CFG.margin, atol=4 * CFG.tremor_std)
    assert DEMO.edge[0, 2] - FRUIT.center[2] == pytest.approx(
        -SCENARIO.fruit.insertion_depth, abs=4 * CFG.tremor_std
    )


def test_stays_inside_the_pulp_by_the_margin() -> None:
    assert STILL.edge is not None and DEMO.edge is not None
    medium, depth = FRUIT.locate(end_points(STILL.edge, STILL.poses))
    assert np.all(medium == PULP)
    np.testing.assert_allclose(depth, -CFG.margin, atol=1e-9)
    medium, depth = FRUIT.locate(end_points(DEMO.edge, DEMO.poses))
    assert np.all(medium == PULP)
    assert np.all(np.abs(depth + CFG.margin) < 4.5 * CFG.tremor_std)


def test_scoop_ends_under_the_axis() -> None:
    assert STILL.edge is not None
    rel = STILL.edge[-1] - FRUIT.center
    # end_angle is the polar angle below the cut face: π/2 is straight under the centre.
    polar = np.arctan2(-rel[2], rel[:2] @ FRUIT.radial[:2])
    assert polar == pytest.approx(CFG.end_angle, abs=1e-9)


def test_tremor_is_present_but_small_and_in_the_physiological_band() -> None:
    assert STILL.edge is not None and DEMO.edge is not None
    tremor = DEMO.edge - STILL.edge
    std = tremor.std(axis=0)
    np.testing.assert_allclose(std, CFG.tremor_std, rtol=0.05)
    assert np.abs(tremor).max() < 6 * CFG.tremor_std
    power = np.abs(np.fft.rfft(tremor, axis=0)) ** 2
    freqs = np.fft.rfftfreq(len(tremor), 1.0 / CFG.rate)
    band = (freqs >= 7.5) & (freqs <= 12.5)
    assert power[band].sum() > 0.95 * power.sum()
    # The orientation trembles too.
    rot_diff = np.abs(DEMO.poses[:, 3:] - STILL.poses[:, 3:]).max()
    assert 0.0 < rot_diff < 0.1


def test_tremor_depends_on_the_seed() -> None:
    other = scripted_demonstration(FRUIT, SCENARIO.fruit, CFG, seed=1)
    again = scripted_demonstration(FRUIT, SCENARIO.fruit, CFG, seed=0)
    assert np.array_equal(again.poses, DEMO.poses)
    assert not np.array_equal(other.poses, DEMO.poses)


# ---------------------------------------------------------------------- CSV
def write_csv(path: Path, demo: Demonstration, columns: tuple[str, ...] = CSV_COLUMNS) -> Path:
    rows = np.column_stack([demo.t, demo.poses])
    with path.open("w", newline="", encoding="utf-8") as fh:
        writer = csv.writer(fh)
        writer.writerow(columns)
        for row in rows:
            writer.writerow([repr(float(v)) for v in row[: len(columns)]])
    return path


def test_csv_round_trip(tmp_path: Path) -> None:
    p = write_csv(tmp_path / "demo.csv", DEMO)
    loaded = load_demonstration_csv(p)
    assert np.array_equal(loaded.t, DEMO.t)
    np.testing.assert_allclose(loaded.poses, DEMO.poses, rtol=0, atol=1e-15)
    assert loaded.edge is None
    # A string path works too.
    assert np.array_equal(load_demonstration_csv(str(p)).poses, loaded.poses)


def test_csv_quaternions_are_normalised_and_made_sign_continuous(tmp_path: Path) -> None:
    flipped = DEMO.poses.copy()
    flipped[1::2, 3:] *= -2.0  # every other quaternion: negated and scaled
    demo = Demonstration(t=DEMO.t, poses=flipped)
    loaded = load_demonstration_csv(write_csv(tmp_path / "flipped.csv", demo))
    np.testing.assert_allclose(loaded.poses, DEMO.poses, atol=1e-12)


def test_csv_arrays_are_read_only(tmp_path: Path) -> None:
    loaded = load_demonstration_csv(write_csv(tmp_path / "demo.csv", DEMO))
    for arr in (loaded.t, loaded.poses):
        with pytest.raises(ValueError, match="read-only"):
            arr[0] = 0.0


def test_csv_missing_columns(tmp_path: Path) -> None:
    p = write_csv(tmp_path / "short.csv", DEMO, columns=CSV_COLUMNS[:-1])
    with pytest.raises(InvalidValueError, match=r"missing columns \['qz'\]"):
        load_demonstration_csv(p)
    empty = tmp_path / "empty.csv"
    empty.write_text("", encoding="utf-8")
    with pytest.raises(InvalidValueError, match="missing columns.*got <empty>"):
        load_demonstration_csv(empty)


def test_csv_too_few_rows(tmp_path: Path) -> None:
    few = Demonstration(t=DEMO.t[: MIN_DEMO_ROWS - 1], poses=DEMO.poses[: MIN_DEMO_ROWS - 1])
    with pytest.raises(
        ShapeError, match=rf"at least {MIN_DEMO_ROWS} rows; got {MIN_DEMO_ROWS - 1}"
    ):
        load_demonstration_csv(write_csv(tmp_path / "few.csv", few))


def test_csv_unsorted_time(tmp_path: Path) -> None:
    t = DEMO.t.copy()
    t[5], t[6] = t[6], t[5]
    p = write_csv(tmp_path / "unsorted.csv", Demonstration(t=t, poses=DEMO.poses))
    with pytest.raises(
        InvalidValueError, match=r"strictly increasing; got t=0.06 then t=0.05 at data rows 6 and 7"
    ):
        load_demonstration_csv(p)
    t = DEMO.t.copy()
    t[3] = t[2]
    p = write_csv(tmp_path / "repeated.csv", Demonstration(t=t, poses=DEMO.poses))
    with pytest.raises(InvalidValueError, match="strictly increasing"):
        load_demonstration_csv(p)


def test_csv_zero_quaternion(tmp_path: Path) -> None:
    poses = DEMO.poses.copy()
    poses[4, 3:] = 0.0
    p = write_csv(tmp_path / "zero.csv", Demonstration(t=DEMO.t, poses=poses))
    with pytest.raises(InvalidValueError, match="quaternion at data row 5 has zero norm"):
        load_demonstration_csv(p)


def test_csv_bad_values(tmp_path: Path) -> None:
    p = write_csv(tmp_path / "demo.csv", DEMO)
    lines = p.read_text(encoding="utf-8").splitlines()
    lines[3] = lines[3].replace(lines[3].split(",")[2], "abc", 1)
    bad = tmp_path / "text.csv"
    bad.write_text("\n".join(lines) + "\n", encoding="utf-8")
    with pytest.raises(InvalidValueError, match="line 4: a value is not a number"):
        load_demonstration_csv(bad)
    lines[3] = ",".join(["nan"] + lines[3].split(",")[1:])
    nan = tmp_path / "nan.csv"
    nan.write_text("\n".join(lines).replace("abc", "0.1") + "\n", encoding="utf-8")
    with pytest.raises(InvalidValueError, match="finite"):
        load_demonstration_csv(nan)
    with pytest.raises(InvalidValueError, match="does not exist"):
        load_demonstration_csv(tmp_path / "nowhere.csv")
