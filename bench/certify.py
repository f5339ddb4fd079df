"""Benchmark of verify.certify: bracket width against eps, and speed against baselines run in
the same process (medians of several runs).

    python bench/certify.py

1. One sphere (r = 0.3 m) in the unit box: certified hole bracket width and cells against eps.
2. The octree against a plain voxel check at the same spacing (cell centres tested against the
   spheres with a KD-tree: what a resolution-bound verifier does, without any certainty).
3. The power certificate with pruned neighbour sets against the same with every sphere.
"""
from __future__ import annotations

import math
import statistics
import time

import numpy as np
from scipy.spatial import cKDTree

from uwcover_verify.certify import certify, power_certificate


def median_time(fn, repeat: int = 5) -> float:
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times)


def voxel_hole_volume(centers, radii, lo, hi, h) -> float:
    """Baseline: hole volume from cell centres at spacing h (no bound on its error). Exact
    for equal radii (the nearest centre decides); the 8 nearest otherwise."""
    n = np.ceil((hi - lo) / h).astype(int)
    axes = [lo[k] + (np.arange(n[k]) + 0.5) * (hi[k] - lo[k]) / n[k] for k in range(3)]
    pts = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    tree = cKDTree(centers)
    outside = np.ones(len(pts), dtype=bool)
    for s in range(0, len(pts), 1 << 18):
        p = pts[s:s + (1 << 18)]
        d, i = tree.query(p, k=min(8, len(centers)))
        d = d.reshape(len(p), -1)
        i = i.reshape(len(p), -1)
        outside[s:s + len(p)] = (d > radii[i]).all(axis=1)
    return float(outside.mean() * np.prod(hi - lo))


def main() -> None:
    rng = np.random.default_rng(7)
    lo, hi = np.zeros(3), np.ones(3)
    truth = 1.0 - 4.0 / 3.0 * math.pi * 0.3**3
    print("1. one sphere r=0.3 in the unit box, analytic hole", f"{truth:.6f} m^3")
    print(f"{'eps':>8} {'lower':>9} {'upper':>9} {'width':>9} {'width/eps':>9} "
          f"{'cells':>9} {'time s':>8}")
    for eps in (0.1, 0.05, 0.025, 0.0125, 0.00625, 0.003125):
        cert = certify([[0.5, 0.5, 0.5]], [0.3], lo, hi, eps)
        t = median_time(lambda: certify([[0.5, 0.5, 0.5]], [0.3], lo, hi, eps), 3)
        w = cert.hole_volume_upper - cert.hole_volume_lower
        cells = (cert.n_covered_free + cert.n_covered_mixed + cert.n_solid + cert.n_hole
                 + cert.n_undecided)
        print(f"{eps:8.5f} {cert.hole_volume_lower:9.6f} {cert.hole_volume_upper:9.6f} "
              f"{w:9.6f} {w / eps:9.4f} {cells:9d} {t:8.4f}")

    print("\n2. octree vs voxel centres, 50 spheres r=15 m in a 100 m box")
    lo2, hi2 = np.zeros(3), np.full(3, 100.0)
    centers = rng.uniform(10.0, 90.0, (50, 3))
    radii = np.full(50, 15.0)
    for eps in (2.0, 1.0):
        cert = certify(centers, radii, lo2, hi2, eps)
        t_oct = median_time(lambda: certify(centers, radii, lo2, hi2, eps), 3)
        vox = voxel_hole_volume(centers, radii, lo2, hi2, eps)
        t_vox = median_time(lambda: voxel_hole_volume(centers, radii, lo2, hi2, eps), 3)
        print(f"eps {eps} m: bracket [{cert.hole_volume_lower:.0f}, {cert.hole_volume_upper:.0f}]"
              f" m^3, voxel {vox:.0f} m^3; max cells/level {cert.max_level_cells}; "
              f"octree {t_oct:.3f} s, voxel {t_vox:.3f} s, ratio {t_oct / t_vox:.2f}")

    print("\n3. power certificate, pruned (32 neighbours) vs every sphere, unit-cube density")
    for n in (20, 50, 200):
        side = (n / 20.0) ** (1 / 3)
        hi3 = np.full(3, side)
        c = rng.uniform(0.0, side, (n, 3))
        r = rng.uniform(0.2, 0.45, n)
        pruned = median_time(lambda: power_certificate(c, r, lo, hi3))
        full = median_time(lambda: power_certificate(c, r, lo, hi3, neighbours=None))
        cert = power_certificate(c, r, lo, hi3)
        print(f"n={n:4d}: pruned {pruned * 1e3:7.1f} ms, all {full * 1e3:7.1f} ms, "
              f"ratio {pruned / full:.2f}; covered={cert.covered} "
              f"volume error {cert.volume_rel_error:.1e}")


if __name__ == "__main__":
    main()
