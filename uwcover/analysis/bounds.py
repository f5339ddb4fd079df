"""Lower bounds on how many robots a workspace needs, from volume alone.

Each ship drops its robots in manifest order, so a ship that drops k robots brings exactly
the balls of its first k. A network without sensing holes covers the free water, so its balls'
volumes add up to at least the free volume V: the fewest robots K = sum_s k_s with
sum_s P_s(k_s) >= V, where P_s(k) is the total ball volume of ship s's first k robots, is a
true lower bound (the *ball-volume bound*); we minimise over every split of K between the
ships (:func:`fewest_robots`).

The *BCC bound* asks for theta * V instead, theta = 1.4635: the thickness of the thinnest
lattice covering of space by congruent balls (the body-centred cubic lattice; Kershner's
argument gives the matching bound for lattice coverings). It holds for lattice coverings of
congruent balls, not for free placements of the fleet's mixed radii, so it is a reference
for "as well as the best lattice would do", not a theorem about this fleet.

V is the workspace box minus the obstacles' volume inside it, where that volume is known:
spheres and boxes exactly (as the scene states them: the meshes engine and verifier use are
inscribed, a little smaller, so V errs low); a heightfield seabed by an upper bound of its
solid in the box (each grid cell solid up from its shallowest node: a triangulated floor
never rises above that); other obstacles by their mesh volume, at most their bounding box's
part in the box. Subtracting too much only lowers V, so the bound stays a lower bound;
:attr:`FreeVolume.exact` says when V is exact.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from uwcover.analysis.thickness import ball_box_volume
from uwcover.scene import Box, Cylinder, Heightfield, Scene, Sphere

#: Thickness of the body-centred cubic covering, the thinnest lattice covering of 3-space
#: by congruent balls (5 sqrt(5) pi / 24).
BCC_THICKNESS = float(5.0 * np.sqrt(5.0) * np.pi / 24.0)  # 1.46350


def ball_volumes(radii) -> np.ndarray:
    """4/3 pi r^3 [m^3] of each radius: ``(n,) float`` [m] -> ``(n,) float``."""
    r = np.asarray(radii, dtype=float)
    return 4.0 / 3.0 * np.pi * r ** 3


def prefix_volumes(radii) -> np.ndarray:
    """P(k), the total ball volume [m^3] of a ship's first k robots, k = 0..n:
    ``(n,) float`` radii [m] in drop order -> ``(n + 1,) float``."""
    return np.concatenate([[0.0], np.cumsum(ball_volumes(radii))])


def fewest_robots(fleet: list[np.ndarray], target: float) -> int | None:
    """The smallest K = sum_s k_s such that sum_s P_s(k_s) >= ``target`` [m^3], over every
    split of K between the ships; ``None`` when all robots together fall short.

    ``fleet``: each ship's radii [m] in drop order (``(n_s,) float``). Exact dynamic program:
    ``best[K]``, the most volume K robots can bring, built one ship at a time."""
    best = np.array([0.0])
    for radii in fleet:
        p = prefix_volumes(radii)
        nxt = np.full(len(best) + len(p) - 1, -np.inf)
        for k, pk in enumerate(p):
            nxt[k:k + len(best)] = np.maximum(nxt[k:k + len(best)], best + pk)
        best = nxt
    enough = np.flatnonzero(best >= target)
    return int(enough[0]) if len(enough) else None


@dataclass(frozen=True)
class FreeVolume:
    """Free water in the workspace [m^3]: ``box`` minus ``obstacles`` (their volume in the
    box, or an upper bound of it). ``exact``: every obstacle's volume in the box was computed
    exactly and no two obstacles' bounding boxes overlap."""

    box: float
    obstacles: float

    exact: bool

    @property
    def volume(self) -> float:
        return max(self.box - self.obstacles, 0.0)


def _box_overlap(a_lo, a_hi, b_lo, b_hi) -> float:
    """Volume [m^3] of the intersection of two axis-aligned boxes."""
    side = np.minimum(np.asarray(a_hi, float), b_hi) - np.maximum(np.asarray(a_lo, float), b_lo)
    return float(np.prod(np.clip(side, 0.0, None)))


def _seabed_in_box(ob: Heightfield, scene: Scene, k: int, lo: np.ndarray, hi: np.ndarray
                   ) -> tuple[float, np.ndarray, np.ndarray]:
    """An upper bound [m^3] of a seabed's solid inside the box, and the solid's bounding box:
    each grid cell counts as solid from its shallowest node down (depth grows with z)."""
    from uwcover.geometry.heightfield import seabed_grid

    grid = seabed_grid(ob, scene.path or "<scene>", f"obstacles[{k}]")
    x, y, depth = grid.x, grid.y, np.asarray(grid.depth, dtype=float)
    top = np.minimum.reduce([depth[:-1, :-1], depth[1:, :-1], depth[:-1, 1:], depth[1:, 1:]])
    wx = np.clip(np.minimum(x[1:], hi[0]) - np.maximum(x[:-1], lo[0]), 0.0, None)
    wy = np.clip(np.minimum(y[1:], hi[1]) - np.maximum(y[:-1], lo[1]), 0.0, None)
    height = np.clip(hi[2] - np.maximum(top, lo[2]), 0.0, hi[2] - lo[2])
    solid = float((wx[:, None] * wy[None, :] * height).sum())
    b_lo = np.array([x[0], y[0], float(depth.min())])
    b_hi = np.array([x[-1], y[-1], max(float(hi[2]), float(depth.max()))])
    return solid, b_lo, b_hi


def free_volume(scene: Scene) -> FreeVolume:
    """The free water of ``scene``'s workspace (see the module docstring)."""
    ws = scene.workspace
    lo, hi = np.array(ws.min, float), np.array(ws.max, float)
    taken, exact, boxes = 0.0, True, []
    meshes = None
    for k, ob in enumerate(scene.obstacles):
        if isinstance(ob, Sphere):
            c, r = np.array(ob.center, float), float(ob.radius)
            taken += float(ball_box_volume(c[None], [r], lo, hi)[0])
            boxes.append((c - r, c + r))
            continue
        if isinstance(ob, Box):
            taken += _box_overlap(ob.min, ob.max, lo, hi)
            boxes.append((np.array(ob.min, float), np.array(ob.max, float)))
            continue
        if isinstance(ob, Heightfield):
            solid, b_lo, b_hi = _seabed_in_box(ob, scene, k, lo, hi)
            taken += solid
            boxes.append((b_lo, b_hi))
            exact = False
            continue
        if meshes is None:
            from uwcover.geometry.shapes import obstacle_meshes

            meshes = obstacle_meshes(scene)
        v = np.asarray(meshes[k].vertices, dtype=float)
        b_lo, b_hi = v.min(axis=0), v.max(axis=0)
        boxes.append((b_lo, b_hi))
        in_box = _box_overlap(b_lo, b_hi, lo, hi)
        solid = (np.pi * ob.radius ** 2 * ob.height if isinstance(ob, Cylinder)
                 else abs(float(meshes[k].volume)))
        inside = bool(np.all(b_lo >= lo) and np.all(b_hi <= hi))
        # A cylinder wholly inside the box is exact; a mesh's volume is its polygonal solid's.
        exact &= inside and isinstance(ob, Cylinder)
        taken += min(solid, in_box)
    for i in range(len(boxes)):
        for j in range(i):
            a, b = scene.obstacles[i], scene.obstacles[j]
            if isinstance(a, Sphere) and isinstance(b, Sphere):  # bounding boxes say too much
                apart = float(np.linalg.norm(np.subtract(a.center, b.center))) >= a.radius + b.radius
            else:
                apart = _box_overlap(*boxes[i], *boxes[j]) == 0
            exact &= apart
    return FreeVolume(box=ws.volume, obstacles=taken, exact=exact)


@dataclass(frozen=True)
class Bounds:
    """Volume lower bounds of one workspace and fleet. ``ball``: fewest robots whose balls'
    volume reaches the free volume; ``bcc``: reaching BCC_THICKNESS times it (a lattice
    reference). ``None``: the whole fleet falls short."""

    free: FreeVolume
    ball: int | None
    bcc: int | None
    theta: float = BCC_THICKNESS

    def to_json(self) -> dict:
        return {"free_volume_m3": self.free.volume, "box_volume_m3": self.free.box,
                "obstacle_volume_m3": self.free.obstacles, "free_volume_exact": self.free.exact,
                "ball_volume_bound": self.ball, "bcc_covering_bound": self.bcc,
                "bcc_thickness": self.theta}


def fleet_radii(scene: Scene) -> list[np.ndarray]:
    """Each ship's r_dc [m] in drop order."""
    return [np.array([r.r_dc for r in ship.robots], dtype=float) for ship in scene.ships]


def volume_bounds(scene: Scene) -> Bounds:
    """Both bounds for ``scene``'s workspace, obstacles and fleet (each ship's supply as
    the scene gives it: pass :func:`uwcover.analysis.estimate.open_scene` for an unlimited
    one)."""
    free = free_volume(scene)
    fleet = fleet_radii(scene)
    return Bounds(free, fewest_robots(fleet, free.volume), fewest_robots(fleet, BCC_THICKNESS * free.volume))
