"""The widest way into a point of a scene's water: the bottleneck clearance of the best path.

On a lattice of step ``--step`` over the box ``--lo`` .. ``--hi`` (scene coordinates), each
point's clearance is the smaller of its distance to the nearest obstacle surface (Open3D)
and its depth below the sea surface (the verifier's measure, ``verify.reach.clearance``).
The script bisects for the largest ``c`` such that the lattice points of clearance at least
``c`` join (26-neighbours) the point of largest clearance farther than ``--far`` from the
target to the lattice point nearest ``--to``: a robot of radius ``r`` gets in only if ``c``
is at least about ``r`` (within a lattice step). Paths that leave the box are not seen, so
the box must hold the way in. Prints the source, both clearances and the bottleneck.

    python bench/necks.py scenes/seabed.toml --lo 100 170 0 --hi 140 212 20 --step 0.125 \\
        --to 112.5 200 15
"""
from __future__ import annotations

import argparse

import numpy as np
from scipy import ndimage

from uwcover.scene import load_scene
from uwcover_verify.geometry import Obstacles
from uwcover_verify.reach import clearance


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scene")
    ap.add_argument("--lo", type=float, nargs=3, required=True, help="box corner [m]")
    ap.add_argument("--hi", type=float, nargs=3, required=True, help="box corner [m]")
    ap.add_argument("--step", type=float, default=0.125, help="lattice step [m]")
    ap.add_argument("--to", type=float, nargs=3, required=True, help="the point to reach [m]")
    ap.add_argument("--far", type=float, default=25.0, help="the source lies farther than this from it [m]")
    a = ap.parse_args()
    obstacles = Obstacles.from_scene(load_scene(a.scene))
    lo, hi, to = np.array(a.lo), np.array(a.hi), np.array(a.to)
    axes = [np.arange(lo[k], hi[k] + 1e-9, a.step) for k in range(3)]
    pts = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1)
    shape = pts.shape[:3]
    flat = pts.reshape(-1, 3)
    c = clearance(obstacles, flat, cap=float(np.max(hi - lo)))
    c[obstacles.contains(flat)] = 0.0          # rock: distance to its surface is no clearance
    c = c.reshape(shape)
    dst = tuple(int(round((to[k] - lo[k]) / a.step)) for k in range(3))
    far = np.linalg.norm(pts - to, axis=-1) > a.far
    src = np.unravel_index(int(np.argmax(np.where(far, c, -1.0))), shape)
    print(f"source {np.round(pts[src], 3).tolist()} clearance {c[src]:.3f} m; "
          f"target {np.round(pts[dst], 3).tolist()} clearance {c[dst]:.3f} m")
    low, high = 0.0, float(min(c[src], c[dst]))
    structure = np.ones((3, 3, 3), dtype=bool)
    for _ in range(24):
        mid = 0.5 * (low + high)
        lab, _ = ndimage.label(c >= mid, structure=structure)
        if lab[src] and lab[src] == lab[dst]:
            low = mid
        else:
            high = mid
    print(f"bottleneck clearance {low:.3f} m on a {a.step:g} m lattice "
          f"(a robot of radius r fits through if r is below it, within a step)")


if __name__ == "__main__":
    main()
