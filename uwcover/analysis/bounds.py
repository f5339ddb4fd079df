"""Lower bounds on how many robots a workspace needs, from volume alone, and from volume and
the links every robot after a ship's first needs.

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

The *link bound* (:func:`linked_robots`) counts the links too. The verifier's network
(``downlink``) reaches every robot from a ship's first robot by directed links, and a link
m -> n needs ||n - m|| <= r_m (m's r_dc; Section 2.2). Take the robots in breadth-first
order from the first robots (at most one a ship): each one after them has an earlier host
m within r_m, so its ball adds at most vol(B_n) - vol(B_n ∩ B_m) to the union of the balls
before it; that lens only shrinks as the two centres part, so it is at least the lens at
distance r_m. With a fleet of one range r the lens at d = r is 5/12 pi r^3 (the lens of two
radius-r balls at d <= r is pi (4r + d)(2r - d)^2 / 12), so each robot after a first adds at
most 4/3 pi r^3 - 5/12 pi r^3 = 11/12 pi r^3. With mixed ranges a robot of range r_n gets
the smallest lens over every range r_m of the fleet as host (of any ship: the verifier lets a
ship's robots link through another's), with m at distance r_m; a first robot brings its whole
ball. (The largest range alone would not give a bound: a 100 m robot 50 m from a 50 m host
holds the host's ball and adds 4/3 pi (100^3 - 50^3) = 3.67e6 m^3, more than
11/12 pi 100^3 = 2.88e6.) Then, as for the ball-volume bound, the fewest K = sum_s k_s whose gains reach V, over
every split between the ships. Valid for any covering of the free water by balls in which
every robot is reached from a ship's first robot by directed links; each gain <= its ball's
volume, so it is never below the ball-volume bound. Where a scene keeps the ranges apart
(``sensing.ranges = "separate"``) the balls are the sensing range r_d and a link needs the
host's r_c; otherwise both are r_dc. Like every bound here it bounds a true
covering of the water: a placement the verifier passes at a resolution h covers the voxel
centres, which could in principle miss gaps narrower than h between them.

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

    ``fleet``: each ship's radii [m] in drop order (``(n_s,) float``)."""
    return _fewest([ball_volumes(radii) for radii in fleet], target)


def _fewest(gains: list[np.ndarray], target: float) -> int | None:
    """The smallest K = sum_s k_s whose first k_s ``gains`` of each ship (``(n_s,) float``
    [m^3], in drop order) add up to ``target`` [m^3]; ``None`` when all fall short. Exact
    dynamic program: ``best[K]``, the most K robots can bring, built one ship at a time."""
    best = np.array([0.0])
    for g in gains:
        p = np.concatenate([[0.0], np.cumsum(np.asarray(g, dtype=float))])
        nxt = np.full(len(best) + len(p) - 1, -np.inf)
        for k, pk in enumerate(p):
            nxt[k:k + len(best)] = np.maximum(nxt[k:k + len(best)], best + pk)
        best = nxt
    enough = np.flatnonzero(best >= target)
    return int(enough[0]) if len(enough) else None


def lens_volume(r1, r2, d) -> np.ndarray:
    """Volume [m^3] of the intersection of balls of radii ``r1``, ``r2`` [m] whose centres
    are ``d`` [m] apart (broadcast arrays): the smaller ball when one holds the other, 0 when
    they are apart, else pi (r1 + r2 - d)^2 (d^2 + 2 d (r1 + r2) - 3 (r1 - r2)^2) / (12 d)
    (which is pi (4r + d)(2r - d)^2 / 12 for r1 = r2 = r)."""
    r1, r2, d = np.broadcast_arrays(*(np.asarray(x, dtype=float) for x in (r1, r2, d)))
    inside = d <= np.abs(r1 - r2)
    apart = d >= r1 + r2
    safe = np.where(inside | apart, 1.0, d)   # the formula's division, only where it applies
    lens = (np.pi * (r1 + r2 - safe) ** 2 * (safe ** 2 + 2 * safe * (r1 + r2) - 3 * (r1 - r2) ** 2)
            / (12 * safe))
    small = 4.0 / 3.0 * np.pi * np.minimum(r1, r2) ** 3
    return np.where(inside, small, np.where(apart, 0.0, lens))


def link_gains(radii, hosts, reach=None) -> np.ndarray:
    """The most new volume [m^3] a robot of each of ``radii`` (``(n,) float`` [m]) can add
    when it sits within link range of a host: its ball less the smallest lens with a host
    ball, the host ``reach`` (its link range) away. ``hosts``: the hosts' ball radii
    (``(h,) float`` [m]); ``reach``: their link ranges (default: ``hosts``, the paper's one
    range for both)."""
    r = np.asarray(radii, dtype=float)[:, None]
    h = np.asarray(hosts, dtype=float)[None, :]
    c = h if reach is None else np.asarray(reach, dtype=float)[None, :]
    return ball_volumes(r[:, 0]) - lens_volume(r, h, c).min(axis=1)


def linked_robots(fleet: list[np.ndarray], target: float, reach: list[np.ndarray] | None = None) -> int | None:
    """The link bound (module docstring): the smallest K = sum_s k_s such that each ship's
    first robot's ball plus the link gains (:func:`link_gains`, every robot of the fleet a
    possible host) of its next k_s - 1 reach ``target`` [m^3]; ``None`` when the whole fleet
    falls short. ``fleet``: each ship's ball radii [m] in drop order (``(n_s,) float``);
    ``reach``: their link ranges, the same shapes (default: ``fleet``)."""
    reach = fleet if reach is None else reach
    ships = [(np.asarray(r, dtype=float), np.asarray(c, dtype=float)) for r, c in zip(fleet, reach) if len(r)]
    if not ships:
        return None
    pairs = np.unique(np.concatenate([np.stack([r, c], axis=1) for r, c in ships]), axis=0)
    gains = [np.concatenate([ball_volumes(r[:1]), link_gains(r[1:], pairs[:, 0], pairs[:, 1])])
             for r, _ in ships]
    return _fewest(gains, target)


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
    reference); ``linked``: the link bound (:func:`linked_robots`). ``None``: the whole
    fleet falls short."""

    free: FreeVolume
    ball: int | None
    bcc: int | None
    theta: float = BCC_THICKNESS
    linked: int | None = None

    def to_json(self) -> dict:
        return {"free_volume_m3": self.free.volume, "box_volume_m3": self.free.box,
                "obstacle_volume_m3": self.free.obstacles, "free_volume_exact": self.free.exact,
                "ball_volume_bound": self.ball, "bcc_covering_bound": self.bcc,
                "bcc_thickness": self.theta, "link_bound": self.linked}


def fleet_radii(scene: Scene) -> list[np.ndarray]:
    """Each ship's coverage ranges [m] in drop order: r_d where the scene keeps the ranges
    apart, else r_dc (the balls the verifier judges coverage with)."""
    return [np.array([_range(r, "r_d") for r in ship.robots], dtype=float) for ship in scene.ships]


def fleet_reach(scene: Scene) -> list[np.ndarray]:
    """Each ship's link ranges [m] in drop order: r_c where the scene keeps the ranges apart,
    else r_dc."""
    return [np.array([_range(r, "r_c") for r in ship.robots], dtype=float) for ship in scene.ships]


def _range(spec, name: str) -> float:
    value = getattr(spec, name, None)   # None: the paper's one range, r_dc, for both
    return float(spec.r_dc if value is None else value)


def volume_bounds(scene: Scene) -> Bounds:
    """The three bounds for ``scene``'s workspace, obstacles and fleet (each ship's supply as
    the scene gives it: pass :func:`uwcover.analysis.estimate.open_scene` for an unlimited
    one)."""
    free = free_volume(scene)
    fleet = fleet_radii(scene)
    return Bounds(free, fewest_robots(fleet, free.volume), fewest_robots(fleet, BCC_THICKNESS * free.volume),
                  linked=linked_robots(fleet, free.volume, fleet_reach(scene)))
