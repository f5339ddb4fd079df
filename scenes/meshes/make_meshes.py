"""Regenerate the example obstacle meshes of this folder (deterministic: fixed seed, no input).

    python scenes/meshes/make_meshes.py

rock.stl  (binary STL) a boulder of unit size: an icosphere (subdivision 2) whose vertex radii
          are drawn from a seeded generator and smoothed. Radii stay positive, so every face
          projects onto its own patch of the unit sphere and the mesh stays a closed,
          non-self-intersecting solid. Scale it in the scene (``scale = 20`` is a 20 m rock).
arch.obj  (OBJ) a rock arch in metres: a 60 m wide, 30 m high block with a semicircular
          tunnel of radius 18 m, 20 m thick along y. Its feet stand on z = 0 and it rises to
          z = -30 (the scene frame: depth grows with z, so "up" is -z). The tunnel runs along
          y and is open at the bottom: the seabed under the feet closes it, and a robot can
          swim through it.
hull.obj  (OBJ) an open ship's hull in metres, as a wreck leaves it: the hull plating alone, no
          deck and an open transom, 40 m long (x), 10 m beam (y), the keel 6 m below the deck
          edge (z = 0 at the deck edge, the keel at z = +6: depth grows with z). An open
          surface: a scene closes it with ``close = "surface"`` (a plated shell) or ``"voxel"``.
cave.stl  (binary STL) a rock block in metres with a sealed pocket: 40 x 40 x 20 m (corner at the
          origin), and inside it a 12 x 12 x 8 m void (corner at (14, 14, 6)) whose faces point
          into the void. The pocket is water no robot can reach.
shallow.npy  (NumPy) a shallow seabed, depth [m] on a 41 x 31 grid (cell 15 m: 600 x 450 m):
          a gentle bank from 1 m deep in one corner to 6 m in the other, with seeded ripples.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import trimesh

HERE = Path(__file__).resolve().parent
ROCK_SEED = 20210510
ROCK_SUBDIVISIONS = 2
ARCH_HALF_WIDTH = 30.0   # [m]
ARCH_HEIGHT = 30.0       # [m]
ARCH_TUNNEL_RADIUS = 18.0  # [m]
ARCH_THICKNESS = 20.0    # [m] along y
ARCH_ARC_SECTIONS = 32
HULL_LENGTH = 40.0       # [m] along x
HULL_BEAM = 10.0         # [m] along y
HULL_DEPTH = 6.0         # [m] deck edge to keel
HULL_SECTIONS = (41, 17)  # grid nodes along the length and across the hull
SHALLOW_SEED = 20240601
SHALLOW_SHAPE = (41, 31)


def rock() -> trimesh.Trimesh:
    """A closed boulder of radius about 1 (see ``rock_radii`` in the README)."""
    sphere = trimesh.creation.icosphere(subdivisions=ROCK_SUBDIVISIONS)
    rng = np.random.default_rng(ROCK_SEED)
    radii = rng.uniform(0.5, 1.5, len(sphere.vertices))
    # Two passes of neighbour averaging turn white noise into lumps.
    neighbours = sphere.vertex_neighbors
    for _ in range(2):
        radii = np.array([0.5 * radii[v] + 0.5 * radii[n].mean() for v, n in enumerate(neighbours)])
    mesh = trimesh.Trimesh(sphere.vertices * radii[:, None], sphere.faces, process=False)
    return _checked(mesh)


def arch() -> trimesh.Trimesh:
    """The arch: a profile in the x-z plane (feet at z = 0, top at z = -H) extruded along y."""
    w, h, r = ARCH_HALF_WIDTH, ARCH_HEIGHT, ARCH_TUNNEL_RADIUS
    corner = np.arctan2(h, w)
    arc = np.linspace(0.0, np.pi, ARCH_ARC_SECTIONS + 1)
    corners = [a for a in (corner, np.pi - corner) if np.min(np.abs(arc - a)) > 1e-9]
    angles = np.sort(np.concatenate([arc, corners]))  # the rectangle's corners are vertices
    # Inner arc and outer rectangle, paired by angle from the tunnel's centre (0, 0): each
    # pair of rays bounds one quad of the profile, so the profile triangulates as a strip.
    inner = np.column_stack([r * np.cos(angles), r * np.sin(angles)])
    with np.errstate(divide="ignore"):
        t = np.minimum(np.abs(w / np.where(np.cos(angles) == 0, 1e-300, np.cos(angles))),
                       h / np.where(np.sin(angles) == 0, 1e-300, np.sin(angles)))
    outer = np.column_stack([t * np.cos(angles), t * np.sin(angles)])
    outer[0], outer[-1] = (w, 0.0), (-w, 0.0)
    profile = np.vstack([inner, outer])  # (2m, 2): x, height above the feet
    m = len(angles)
    quads = [(k, k + 1, m + k + 1, m + k) for k in range(m - 1)]
    cap = np.array([tri for a, b, c, d in quads for tri in ((a, b, c), (a, c, d))])
    # The boundary loop of the profile: inner arc out, foot, outer path back, other foot.
    loop = list(range(m)) + list(range(2 * m - 1, m - 1, -1))
    y0, y1 = -ARCH_THICKNESS / 2, ARCH_THICKNESS / 2
    n = len(profile)
    verts = np.vstack([
        np.column_stack([profile[:, 0], np.full(n, y0), -profile[:, 1]]),
        np.column_stack([profile[:, 0], np.full(n, y1), -profile[:, 1]]),
    ])
    sides = []
    for a, b in zip(loop, loop[1:] + loop[:1]):
        sides += [(b, a, b + n), (a, a + n, b + n)]
    faces = np.vstack([cap, cap[:, ::-1] + n, np.array(sides)])
    verts += 0.0  # no "-0.0" in the file
    return _checked(trimesh.Trimesh(verts, faces, process=True))


def hull() -> trimesh.Trimesh:
    """The open hull: a grid (u along the length, v across) bent into a keel. Sections narrow
    and shoal towards the bow (u = 1) and stay full at the stern (an open transom at u = 0)."""
    nu, nv = HULL_SECTIONS
    u, v = np.meshgrid(np.linspace(0.0, 1.0, nu), np.linspace(-1.0, 1.0, nv), indexing="ij")
    taper = 1.0 - 0.8 * u**2  # bow: 20 % of the beam and depth
    x = HULL_LENGTH * (u - 0.5)
    y = HULL_BEAM / 2 * v * taper
    z = HULL_DEPTH * (1.0 - v**2) * taper
    verts = np.column_stack([x.ravel(), y.ravel(), z.ravel()]) + 0.0
    idx = np.arange(nu * nv).reshape(nu, nv)
    a, b, c, d = idx[:-1, :-1], idx[1:, :-1], idx[1:, 1:], idx[:-1, 1:]
    faces = np.vstack([np.column_stack([a.ravel(), b.ravel(), c.ravel()]),
                       np.column_stack([a.ravel(), c.ravel(), d.ravel()])])
    mesh = trimesh.Trimesh(verts, faces, process=False)
    assert not mesh.is_watertight and mesh.is_winding_consistent
    return mesh


def cave() -> trimesh.Trimesh:
    """The block with its sealed pocket: the outer box and the pocket's box turned inward."""
    outer = trimesh.creation.box(bounds=[[0.0, 0.0, 0.0], [40.0, 40.0, 20.0]])
    pocket = trimesh.creation.box(bounds=[[14.0, 14.0, 6.0], [26.0, 26.0, 14.0]])
    pocket.invert()
    return _checked(trimesh.util.concatenate([outer, pocket]))


def shallow() -> np.ndarray:
    """Depth [m] of the shallow site: a plane from 1 m to 6 m plus ripples, clipped to 0.5..6."""
    rng = np.random.default_rng(SHALLOW_SEED)
    nx, ny = SHALLOW_SHAPE
    i, j = np.meshgrid(np.linspace(0, 1, nx), np.linspace(0, 1, ny), indexing="ij")
    depth = 1.0 + 5.0 * (0.6 * i + 0.4 * j) + 0.3 * rng.standard_normal((nx, ny))
    return np.round(np.clip(depth, 0.5, 6.0), 3)


def _checked(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    if mesh.volume < 0:
        mesh.invert()
    assert mesh.is_watertight and mesh.is_winding_consistent and mesh.volume > 0
    return mesh


def main() -> None:
    rock().export(HERE / "rock.stl", file_type="stl")
    (HERE / "arch.obj").write_text(arch().export(file_type="obj", include_normals=False,
                                                 include_texture=False, header=None))
    cave().export(HERE / "cave.stl", file_type="stl")
    np.save(HERE / "shallow.npy", shallow())
    (HERE / "hull.obj").write_text(hull().export(file_type="obj", include_normals=False,
                                                 include_texture=False, header=None))


if __name__ == "__main__":
    main()
