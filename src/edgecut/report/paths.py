"""Figure of one trial's paths against the true pulp/peel boundary.

:func:`plot_paths` draws the nominal, commanded and executed edge paths in the scooped
segment's mid-plane; :func:`edge_of_poses` gives the knife edge's positions of tool poses.

Built with the object API (no pyplot), as :mod:`edgecut.report.figures`.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from edgecut.exceptions import InvalidValueError
from edgecut.robot.knife import PARING_KNIFE, Knife
from edgecut.sim.visual import COLORS

if TYPE_CHECKING:
    from edgecut.sim.fruit import Fruit
    from edgecut.trial import TrialRecord

__all__ = ["edge_of_poses", "plot_paths"]

_TRUTH_COLORS = {0: "0.6", 1: "tab:green", 2: "tab:blue"}
"""Executed-path colours by medium code (air, pulp, peel), as the rendering's trail."""

_PEEL_SHADE = "#f4b6b6"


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
