r"""Demonstrations: a scripted, human-like kinesthetic scoop, and a user's own from CSV.

The scripted demonstrator guides the blade the way the paper's operator did: the knife
inserted at the rim between pulp and peel of the nominal fruit, the edge then kept
``margin`` inside the boundary (its ends, which a straight edge across the curved boundary
brings closest to the peel) along the scooped segment's mid-plane, down the
peel and under the segment to the fruit's axis. In the mid-plane, with ``u`` the
horizontal unit vector from the axis to the rim and ``θ`` the polar angle below the cut
face, the edge follows

.. math::  p(θ) = C + (r_b - m) (\cos θ\, u - \sin θ\, \hat z)

with the edge facing along the path (``c = dp/dθ / |dp/dθ|``) and the blade's axis
horizontal, across the segment. ``θ`` runs from the insertion angle to ``end_angle`` with a
minimum-jerk time profile (Flash & Hogan 1985, the standard model of human reaching),
and the recorded pose carries a hand's physiological tremor: band-limited 8-12 Hz noise
of ``tremor_std`` per axis (Elble & Koller, *Tremor*, 1990), plus the same in orientation
scaled by the blade length. Poses are the tool frame's, recorded at ``rate``.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from edgecut._validation import as_finite_array
from edgecut.config import DemonstrationConfig, FruitConfig
from edgecut.exceptions import InvalidValueError, ShapeError
from edgecut.robot.knife import PARING_KNIFE, Knife
from edgecut.sim.fruit import Fruit

__all__ = ["Demonstration", "scripted_demonstration", "load_demonstration_csv", "CSV_COLUMNS"]

CSV_COLUMNS = ("t", "x", "y", "z", "qw", "qx", "qy", "qz")
MIN_DEMO_ROWS = 10


@dataclass(frozen=True)
class Demonstration:
    """A recorded tool pose path.

    Attributes:
        t: (T,) sample times (s), strictly increasing.
        poses: (T, 7) tool poses [x, y, z, qw, qx, qy, qz] in the root frame (m, unit quaternion).
        edge: (T, 3) middle of the blade edge (m), when known (scripted demonstrations).
    """

    t: np.ndarray
    poses: np.ndarray
    edge: np.ndarray | None = None


def _mat2quat(rot: np.ndarray) -> np.ndarray:
    q = np.empty(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(rot, dtype=np.float64).reshape(9))
    return q


def _tremor(rng: np.random.Generator, n: int, rate: float, std: float, dims: int) -> np.ndarray:
    """Band-limited (8-12 Hz) noise of the given standard deviation per dimension."""
    if std == 0.0 or n < 4:
        return np.zeros((n, dims))
    freqs = np.fft.rfftfreq(n, 1.0 / rate)
    band = (freqs >= 8.0) & (freqs <= 12.0)
    if not band.any():
        return np.zeros((n, dims))
    spec = np.zeros((len(freqs), dims), dtype=complex)
    k = int(band.sum())
    spec[band] = rng.standard_normal((k, dims)) + 1j * rng.standard_normal((k, dims))
    sig = np.fft.irfft(spec, n=n, axis=0)
    sig /= np.maximum(sig.std(axis=0, keepdims=True), 1e-15)
    return sig * std


_SHARED: dict[Any, Demonstration] = {}
_MAX_SHARED = 32


def shared_demonstration(key: Any, make: Callable[[], Demonstration]) -> Demonstration:
    """The demonstration of ``key``, made once per process by ``make`` (arrays read-only).

    Every environment of a campaign, a protocol stage or a worker replays the same
    scripted demonstration; it is computed once per scenario and knife (``key``), and the
    oldest of more than 32 is forgotten.
    """
    demo = _SHARED.get(key)
    if demo is None:
        demo = make()
        while len(_SHARED) >= _MAX_SHARED:
            _SHARED.pop(next(iter(_SHARED)))
        _SHARED[key] = demo
    return demo


def scripted_demonstration(
    fruit: Fruit,
    cfg: FruitConfig,
    demo: DemonstrationConfig,
    *,
    knife: Knife = PARING_KNIFE,
    seed: int = 0,
) -> Demonstration:
    """Record the scripted scoop on ``fruit`` (normally the scenario's nominal fruit).

    Args:
        fruit: The fruit the demonstrator scoops.
        cfg: The fruit configuration (insertion depth).
        demo: Duration, rate, tremor and margin of the demonstration.
        knife: The knife held at the tool frame.
        seed: Seed of the tremor.

    Returns:
        The demonstration, at ``demo.rate`` Hz over ``demo.duration`` s.
    """
    rng = np.random.default_rng(seed)
    n = int(round(demo.duration * demo.rate)) + 1
    t = np.linspace(0.0, demo.duration, n)
    s = t / demo.duration
    profile = 10 * s**3 - 15 * s**4 + 6 * s**5  # minimum jerk
    start = fruit.rim_point(cfg.insertion_depth, demo.margin, knife.blade_length)
    rel0 = start - fruit.center
    u = fruit.radial
    radius = float(np.linalg.norm(rel0))
    theta0 = math.asin(min(cfg.insertion_depth / radius, 1.0))
    theta = theta0 + (demo.end_angle - theta0) * profile
    e_axis = np.cross(np.array([0.0, 0.0, 1.0]), u)  # horizontal, across the segment
    poses = np.empty((n, 7))
    edge = np.empty((n, 3))
    tremor = _tremor(rng, n, demo.rate, demo.tremor_std, 6)
    zhat = np.array([0.0, 0.0, 1.0])
    for i, th in enumerate(theta):
        direction = math.cos(th) * u - math.sin(th) * zhat
        rb = fruit.edge_radius(direction, demo.margin, knife.blade_length)
        p = fruit.center + rb * direction
        c = -math.sin(th) * u - math.cos(th) * zhat
        rot = knife.rotation_from_blade(e_axis, c)
        # Orientation tremor: a small rotation vector, the blade's tremor over its length.
        rv = tremor[i, 3:] / knife.blade_length
        angle = float(np.linalg.norm(rv))
        dq = np.empty(4)
        mujoco.mju_axisAngle2Quat(dq, rv / max(angle, 1e-12), angle)
        dmat = np.empty(9)
        mujoco.mju_quat2Mat(dmat, dq)
        rot = dmat.reshape(3, 3) @ rot
        p_noisy = p + tremor[i, :3]
        edge[i] = p_noisy
        poses[i, :3] = knife.tool_from_edge(p_noisy, rot)
        poses[i, 3:] = _mat2quat(rot)
    # Sign-continuous quaternions.
    for i in range(1, n):
        if poses[i, 3:] @ poses[i - 1, 3:] < 0.0:
            poses[i, 3:] *= -1.0
    t.setflags(write=False)
    poses.setflags(write=False)
    edge.setflags(write=False)
    return Demonstration(t=t, poses=poses, edge=edge)


def load_demonstration_csv(path: str | Path) -> Demonstration:
    """Load a user's demonstration: a CSV with header ``t,x,y,z,qw,qx,qy,qz``.

    Times in seconds (strictly increasing), positions in metres in the arm's root frame,
    quaternions (w, x, y, z) of the tool frame; they are normalised and made
    sign-continuous.

    Raises:
        InvalidValueError: A missing or unreadable file, text that is not UTF-8 or not
            CSV, missing columns, non-numeric or non-finite values, too few rows, unsorted
            time, or a zero-norm quaternion; the message names the file and row.
    """
    p = Path(path)
    reader: csv.DictReader[str] | None = None
    try:
        with p.open(newline="", encoding="utf-8") as fh:
            reader = csv.DictReader(fh)
            header = reader.fieldnames or []
            missing = [c for c in CSV_COLUMNS if c not in header]
            if missing:
                raise InvalidValueError(
                    f"demonstration {str(p)!r}: missing columns {missing}; expected header "
                    f"{','.join(CSV_COLUMNS)}, got {','.join(header) or '<empty>'}"
                )
            rows = []
            for i, row in enumerate(reader, start=2):
                try:
                    rows.append([float(row[c]) for c in CSV_COLUMNS])
                except (TypeError, ValueError):
                    raise InvalidValueError(
                        f"demonstration {str(p)!r}, line {i}: a value is not a number: {row}"
                    ) from None
    except FileNotFoundError:
        raise InvalidValueError(f"demonstration file {str(p)!r} does not exist") from None
    except UnicodeDecodeError as exc:
        raise InvalidValueError(f"demonstration {str(p)!r} is not UTF-8 text: {exc}") from None
    except csv.Error as exc:  # a NUL byte, an unterminated quote, a field over csv's limit
        line = reader.line_num if reader is not None else 1
        raise InvalidValueError(f"demonstration {str(p)!r}, line {line}: not CSV: {exc}") from None
    except OSError as exc:  # a folder, no permission...
        raise InvalidValueError(f"cannot read demonstration {str(p)!r}: {exc}") from None
    if len(rows) < MIN_DEMO_ROWS:
        raise ShapeError(
            f"demonstration {str(p)!r} must have at least {MIN_DEMO_ROWS} rows; got {len(rows)}"
        )
    data = as_finite_array(rows, f"demonstration {str(p)!r}")
    t = data[:, 0]
    dt = np.diff(t)
    if np.any(dt <= 0.0):
        i = int(np.argmax(dt <= 0.0))
        raise InvalidValueError(
            f"demonstration {str(p)!r}: column t must be strictly increasing; got "
            f"t={t[i]} then t={t[i + 1]} at data rows {i + 1} and {i + 2}"
        )
    quat = data[:, 4:8]
    norms = np.linalg.norm(quat, axis=1)
    if np.any(norms < 1e-9):
        i = int(np.argmax(norms < 1e-9))
        raise InvalidValueError(
            f"demonstration {str(p)!r}: quaternion at data row {i + 1} has zero norm"
        )
    quat = quat / norms[:, None]
    for i in range(1, len(quat)):
        if quat[i] @ quat[i - 1] < 0.0:
            quat[i] *= -1.0
    poses = np.column_stack([data[:, 1:4], quat])
    t.setflags(write=False)
    poses.setflags(write=False)
    return Demonstration(t=t, poses=poses)
