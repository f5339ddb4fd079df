"""Small scenes and deployments with known answers, shared by the verifier's tests."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from uwcover.deployment import Deployment, RobotRecord, ShipRecord
from uwcover.scene import parse_scene

ROOT = Path(__file__).resolve().parents[2]


def scene(lo=(0, 0, 0), hi=(40, 40, 40), ships=((20, 20, 0),), obstacles=(), name="case", path=None,
          body_radius=None):
    """A scene from plain values: ``obstacles`` are TOML-like dicts; files they name are
    relative to ``path`` (a scene file that need not exist). ``body_radius`` [m]: the
    robot's (``sensing.body_radius``), the scene format's default when ``None``."""
    extra = {} if path is None else {"path": path}
    data = {
        "name": name, "seed": 1,
        "workspace": {"min": list(map(float, lo)), "max": list(map(float, hi))},
        "ships": [{"name": f"p{k + 1}", "position": list(map(float, p)), "robots": 1,
                   "manifest": [{"r_dc": 10.0, "speed": 1.0}]} for k, p in enumerate(ships)],
        "obstacles": [dict(o) for o in obstacles],
    }
    if body_radius is not None:
        data["sensing"] = {"body_radius": float(body_radius)}
    return parse_scene(**extra, data=data)


def box(lo, hi) -> dict:
    return {"type": "box", "min": list(map(float, lo)), "max": list(map(float, hi))}


def sphere(c, r) -> dict:
    return {"type": "sphere", "center": list(map(float, c)), "radius": float(r)}


def deployment(positions, radii, *, first=(0,), estimates=None, paths=None, ships=None) -> Deployment:
    """Robots with ids 0..n-1 on ship 0; ``first``: indices given ``index == 1`` (the roots);
    the rest get indices 2, 3, ... (``first=()``: no drop order at all, like a CSV)."""
    robots = []
    nxt = 2
    for k, (p, r) in enumerate(zip(positions, radii)):
        rec = RobotRecord(id=k, r_dc=float(r), position=[float(v) for v in p])
        if first:
            rec.ship = 0
            if k in first:
                rec.index = 1
            else:
                rec.index, nxt = nxt, nxt + 1
        if estimates is not None:
            rec.estimate = [float(v) for v in estimates[k]]
        if paths is not None:
            rec.path = [[float(v) for v in w] for w in paths[k]]
        robots.append(rec)
    dep = Deployment(robots=robots)
    if ships:
        # Every robot is in the water, on ship 0 when there is a drop order: ship 0 dropped them all.
        dep.ships = [ShipRecord(name=f"p{k + 1}", position=list(map(float, p)), robots=len(robots),
                                dropped=len(robots) if first and k == 0 else 0)
                     for k, p in enumerate(ships)]
    return dep


def lattice_case():
    """A good deployment that passes every check: a 60 m cube with one rock, robots on a 15 m
    lattice (r_dc 16 m > 15 * sqrt(3) / 2), each driven down from the surface, estimates
    within 0.5 m. The root sits at the ship, (30, 30, 0)."""
    sc = scene(hi=(60, 60, 60), ships=((30, 30, 0),), obstacles=[sphere((22.5, 22.5, 22.5), 6.0)],
               name="lattice")
    ticks = np.arange(0.0, 61.0, 15.0)
    pts = np.array([(x, y, z) for x in ticks for y in ticks for z in ticks])
    root = int(np.flatnonzero(np.all(pts == (30, 30, 0), axis=1))[0])
    order = [root] + [k for k in range(len(pts)) if k != root]
    pts = pts[order]
    rng = np.random.default_rng(7)
    est = pts + rng.uniform(-0.3, 0.3, pts.shape)
    est[0] = pts[0]
    ship = np.array([30.0, 30.0, 0.0])
    # Along the surface to above the spot, then straight down: clear of the rock.
    paths = [[ship.tolist(), [p[0], p[1], 0.0]] for p in pts]
    paths[0] = [ship.tolist()]
    dep = deployment(pts, np.full(len(pts), 16.0), first=(0,), estimates=est, paths=paths,
                     ships=[(30, 30, 0)])
    return sc, dep


def disk_in_square(rho: float, a: float) -> float:
    """Area [m^2] of a disk of radius ``rho`` centred on a square of half side ``a``."""
    if rho <= 0:
        return 0.0
    if rho <= a:
        return math.pi * rho * rho
    if rho >= a * math.sqrt(2):
        return 4 * a * a
    segment = rho * rho * math.acos(a / rho) - a * math.sqrt(rho * rho - a * a)
    return math.pi * rho * rho - 4 * segment
