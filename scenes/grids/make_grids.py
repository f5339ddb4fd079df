"""Regenerate the seabed grids of this folder from public sample data (deterministic).

    python scenes/grids/make_grids.py

georgia.npz  array ``depth`` (120 x 91, float32) [m], from matplotlib's sample data
             ``topobathy.npz`` (array ``topo``: elevation in metres on a 91 x 120 grid of
             latitude 48-50 N by longitude 122-126 W; Vancouver Island, the Strait of Georgia
             and the Strait of Juan de Fuca). Converted to the scene convention:

             - axes: x = longitude index (east), y = latitude index (north), so the grid is
               ``topo.T`` and ``depth[i, j]`` sits at x = i * cell, y = j * cell;
             - sign: depth grows with z and z = 0 is the sea surface, so z = -elevation;
             - vertical scale 1/5: z = -elevation / 5 (the deepest point, -1437 m, becomes
               287.4 m);
             - land is cut to a plateau 5 m above the sea surface (z = -5): it only has to be
               solid, and its real height would stick far out of the workspace.

             The horizontal cell of the scene (2.5 m, in seabed.toml) shrinks the real
             spacing (about 2.4 km) by about 1000, so the grid spans 297.5 m x 225 m.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib import cbook

HERE = Path(__file__).resolve().parent
DEPTH_DIVISOR = 5.0  # vertical scale 1/5
LAND_PLATEAU_Z = -5.0  # [m]


def georgia() -> np.ndarray:
    """The seabed depth grid (120, 91) float32 [m]."""
    with cbook.get_sample_data("topobathy.npz") as data:
        elevation = np.asarray(data["topo"], dtype=np.float64)  # (lat, lon) [m]
    depth = np.maximum(-elevation / DEPTH_DIVISOR, LAND_PLATEAU_Z).T
    return depth.astype(np.float32)


def main() -> None:
    np.savez_compressed(HERE / "georgia.npz", depth=georgia())


if __name__ == "__main__":
    main()
