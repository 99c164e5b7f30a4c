"""The paring knife held at the tool frame, and the blade frame it defines (a tool, on any arm).

The knife's handle sits in the gripper with the blade along the tool frame's x axis, its
flat in the tool's x-z plane (the PR2's fingers close along y, on the handle's flat
sides) and the sharp edge facing the tool's -z:

* ``e = x_tool``: along the edge, handle to tip;
* ``n = y_tool``: the side normal;
* ``c = -z_tool``: the cutting direction.

The edge runs from ``blade_start`` to ``blade_start + blade_length`` along x at
``z = -edge_offset``; its middle is the point whose path the demonstration draws and where
the tissue's force acts.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Knife", "PARING_KNIFE"]


@dataclass(frozen=True)
class Knife:
    """A straight blade held at the tool frame.

    Attributes:
        blade_length: Length of the edge (m).
        blade_start: Distance of the blade's heel from the tool frame along x (m).
        blade_width: Heel-to-spine width of the blade (m).
        blade_thickness: Thickness of the blade (m).
        edge_offset: Distance of the edge below the tool's x axis, along -z (m).
        mass: Mass of the knife (kg).
    """

    blade_length: float = 0.080
    blade_start: float = 0.020
    blade_width: float = 0.016
    blade_thickness: float = 0.0012
    edge_offset: float = 0.008
    mass: float = 0.050

    @property
    def edge_mid_in_tool(self) -> np.ndarray:
        """(3,) middle of the edge in the tool frame (m)."""
        return np.array([self.blade_start + 0.5 * self.blade_length, 0.0, -self.edge_offset])

    def tool_from_edge(self, edge_position: np.ndarray, rotation: np.ndarray) -> np.ndarray:
        """Tool-frame origin (3,) for an edge middle at ``edge_position`` with tool ``rotation``."""
        return np.asarray(edge_position) - np.asarray(rotation) @ self.edge_mid_in_tool

    @staticmethod
    def rotation_from_blade(e: np.ndarray, c: np.ndarray) -> np.ndarray:
        """Tool rotation (3, 3) whose x is ``e`` and whose -z is ``c`` (``c`` made ⟂ ``e``)."""
        ex = np.asarray(e, dtype=np.float64)
        ex = ex / np.linalg.norm(ex)
        cz = np.asarray(c, dtype=np.float64)
        cz = cz - (cz @ ex) * ex
        cz = cz / np.linalg.norm(cz)
        z = -cz
        y = np.cross(z, ex)
        return np.column_stack([ex, y, z])


PARING_KNIFE = Knife()
"""A kitchen paring knife: 80 mm blade, 16 mm wide, 50 g."""
