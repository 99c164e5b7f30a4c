"""Draw the correction each gain schedule applies at Pr(peel) = 1 along the simulated scoop.

Usage::

    python examples/gain_schedules.py [OUTPUT.png]

Uses only edgecut's public API; the figure is docs/images/gain_schedules.png.
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np

from edgecut.control import (
    ConstantSchedule,
    RadialSchedule,
    SideNormalSchedule,
    TwoPhaseSchedule,
)
from edgecut.report.figures import plot_gain_schedules
from edgecut.robot import Pose
from edgecut.sim import CuttingEnv


def main() -> None:
    out = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(tempfile.mkdtemp()) / "gains.png"
    env = CuttingEnv()
    fruit = env.nominal_fruit
    demo = env.demonstration()
    assert demo.edge is not None
    rotations = np.array([Pose.from_array(p).matrix for p in demo.poses])
    toward_center = -fruit.radial
    schedules = {
        "paper: centre, then up": TwoPhaseSchedule.paper(toward_center, gain=0.01),
        "constant: toward the centre": ConstantSchedule(toward_center, gain=0.01),
        "knife's side normal": SideNormalSchedule(gain=0.01),
        "radial: edge to the centre": RadialSchedule(
            fruit.center, gain=0.01, tool_point=env.knife.edge_mid_in_tool
        ),
    }
    fig = plot_gain_schedules(
        schedules, demo.edge, rotations, center=fruit.center, radial=fruit.radial
    )
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=100)
    print(f"saved {out}")


if __name__ == "__main__":
    main()
