"""Make ``cove.dae``: a seabed patch as an open triangle sheet, exported as a Z-up COLLADA file
the way a simulator world ships its terrain (deterministic: fixed seed, no input).

    python scenes/meshes/make_sheet.py

The sheet is in metres in a right-handed Z-up frame (x east, y north, z = elevation, the sea
surface at z = 0, so the seabed has negative z), centred on the file's origin, like a Gazebo
terrain mesh. It is 200 m (x) by 150 m (y) on a 5 m grid (41 x 31 nodes, 2400 triangles),
one-sided (faces up) and open: nothing closes it, nothing lies under it. A scene reads it
with ``close = "below"`` (scenes/cove.toml): the sheet is the top of the seabed.

The seabed, as depth d = -z [m]:
- a plain deepening from 14 m in the west to 30 m in the east;
- a ridge running north-south, 9 m high, 13 m wide (Gaussian), its crest bending east in the
  north (x = 25 m at y = -75 m to x = 40 m at y = 75 m);
- a shoal along the north edge, 4 m deep at the edge, cut by a bay 50 m wide (x from about
  -75 to -25 m) that keeps the plain's depth into the shoal;
- ripples: 0.3 m, drawn once by ``numpy.random.default_rng(SEED)`` and smoothed.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
SEED = 20250120
SIZE = (200.0, 150.0)   # [m] x, y
CELL = 5.0              # [m]
RIPPLE = 0.3            # [m] amplitude of the ripples


def depth(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """The seabed's depth [m] (positive down) at file coordinates x, y [m] (both (nx, ny))."""
    d = 22.0 + 8.0 * x / (SIZE[0] / 2)                         # plain: 14 m west, 30 m east
    crest = 32.5 + 7.5 * y / (SIZE[1] / 2)                     # ridge crest: x = 25 .. 40 m
    d = d - 9.0 * np.exp(-0.5 * ((x - crest) / 6.5) ** 2)      # ridge, 9 m high
    shoal = 1.0 / (1.0 + np.exp(-(y - 45.0) / 6.0))            # 0 south .. 1 at the north edge
    bay = np.exp(-0.5 * ((x + 50.0) / 12.0) ** 4)              # 1 in the bay, 0 beyond it
    return d + shoal * (1.0 - bay) * (4.0 - d)                 # the shoal rises to 4 m deep


def grid() -> tuple[np.ndarray, np.ndarray]:
    """Vertices ``(n, 3)`` [m] (Z-up: z = -depth) and faces ``(m, 3)`` (counterclockwise seen
    from above, so the faces' normals point up, +z) of the sheet."""
    nx, ny = int(round(SIZE[0] / CELL)) + 1, int(round(SIZE[1] / CELL)) + 1
    xs = np.linspace(-SIZE[0] / 2, SIZE[0] / 2, nx)
    ys = np.linspace(-SIZE[1] / 2, SIZE[1] / 2, ny)
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    rng = np.random.default_rng(SEED)
    noise = rng.uniform(-1.0, 1.0, (nx, ny))
    for _ in range(2):  # neighbour averaging: lumps, not white noise
        padded = np.pad(noise, 1, mode="edge")
        noise = (padded[1:-1, 1:-1] * 4 + padded[:-2, 1:-1] + padded[2:, 1:-1]
                 + padded[1:-1, :-2] + padded[1:-1, 2:]) / 8
    noise *= RIPPLE / np.abs(noise).max()
    z = -(depth(gx, gy) + noise)
    vertices = np.column_stack([gx.ravel(), gy.ravel(), z.ravel()])
    idx = np.arange(nx * ny).reshape(nx, ny)
    a, b = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel()
    c, d = idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()
    faces = np.concatenate([np.column_stack([a, b, c]), np.column_stack([a, c, d])])
    return vertices, faces


def collada(vertices: np.ndarray, faces: np.ndarray, name: str = "cove") -> str:
    """A minimal COLLADA 1.4.1 document: one geometry, one node, ``<up_axis>Z_UP``, metres.
    Numbers are written with a fixed format, so the file is the same bytes every time."""
    pos = " ".join(f"{v:.3f}" for v in vertices.ravel())
    tri = " ".join(str(int(i)) for i in faces.ravel())
    return f"""<?xml version="1.0" encoding="utf-8"?>
<COLLADA xmlns="http://www.collada.org/2005/11/COLLADASchema" version="1.4.1">
  <asset>
    <contributor><authoring_tool>uwcover scenes/meshes/make_sheet.py</authoring_tool></contributor>
    <unit name="meter" meter="1"/>
    <up_axis>Z_UP</up_axis>
  </asset>
  <library_geometries>
    <geometry id="{name}-mesh" name="{name}">
      <mesh>
        <source id="{name}-positions">
          <float_array id="{name}-positions-array" count="{vertices.size}">{pos}</float_array>
          <technique_common>
            <accessor source="#{name}-positions-array" count="{len(vertices)}" stride="3">
              <param name="X" type="float"/>
              <param name="Y" type="float"/>
              <param name="Z" type="float"/>
            </accessor>
          </technique_common>
        </source>
        <vertices id="{name}-vertices">
          <input semantic="POSITION" source="#{name}-positions"/>
        </vertices>
        <triangles count="{len(faces)}">
          <input semantic="VERTEX" source="#{name}-vertices" offset="0"/>
          <p>{tri}</p>
        </triangles>
      </mesh>
    </geometry>
  </library_geometries>
  <library_visual_scenes>
    <visual_scene id="scene" name="scene">
      <node id="{name}" name="{name}">
        <instance_geometry url="#{name}-mesh"/>
      </node>
    </visual_scene>
  </library_visual_scenes>
  <scene>
    <instance_visual_scene url="#scene"/>
  </scene>
</COLLADA>
"""


def main() -> None:
    vertices, faces = grid()
    (HERE / "cove.dae").write_text(collada(vertices, faces), encoding="utf-8")


if __name__ == "__main__":
    main()
