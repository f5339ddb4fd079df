"""The ``consistency`` check: the deployment record against itself, the scene and the geometry.

A record can lie where no other check looks: it may list more robots on a ship than the ship
carries, claim a ship dropped robots that are not there, give two robots one drop index, or
record links the geometry refutes (or none at all). What is compared, and why each is a
contradiction:

- **ships**: the record's ships are the scene's (same count, same positions, within 1e-6 of
  the workspace's scale); each ship's robots listed (``ship == k``) are at most the
  ``ships[k].robots`` it carries, and those out of the ship (any status but ``in_ship``)
  are exactly its ``dropped``: the engine lists every robot it carried, so a ship that
  dropped 17 with 16 robots out is a lie, and so are ten extra robots on a full ship.
- **indexes**: a drop index is a robot's place in its ship's drop order, so no two robots
  of one ship share one, and none exceeds the robots the ship carries.
- **edges**: every recorded edge ``a -> b`` is a link of the verifier's own rule
  (:func:`verify.links.find_links`: ``|b - a| <= r_a^dc`` on a segment no obstacle cuts,
  true positions), between two placed robots, weighted by the measured range within
  max(1 m, 6 range sigma) of the distance. A run's record (it lists ships and its
  ``status`` is a run's, not ``external``) with no edges while the geometry gives links
  fails, naming how many: it hides the network it claims. Another tool's record
  (``external``) need not record edges. Links the geometry gives that a record with edges leaves out are
  counted (``links_not_recorded``), not failed: the engine's line of sight is its own
  geometry, so a grazing segment may fall either way.
- **paths** start at their ship's drop point; **times**: ``t_drop <= t_arrive``;
  **references**: every ``host`` and ``replaces`` names a robot of the record, every
  ``ship`` a ship of the scene; **roots**: a first robot (``index == 1``) sits at its
  ship's drop point.

A deployment without ships, edges or drop order (a CSV) has nothing to contradict.
"""
from __future__ import annotations

from collections import Counter, defaultdict

import numpy as np

from uwcover_verify.links import Links, find_links
from uwcover_verify.verdict import CheckResult

KINDS = ("edges", "paths", "ships", "indexes", "times", "references", "roots")


def at_drop_point(r, ships: np.ndarray, tol: float) -> bool:
    """Whether robot record ``r`` (index 1) sits at its ship's drop point (any scene ship when
    it names none)."""
    if not len(ships):
        return False
    p = np.asarray(r.position, dtype=float)
    if r.ship is not None:
        return r.ship < len(ships) and float(np.linalg.norm(p - ships[r.ship])) <= tol
    return bool((np.linalg.norm(ships - p, axis=1) <= tol).any())


def consistency_check(deployment, scene, obstacles, tol: float, links: Links | None = None) -> CheckResult:
    """The record against itself, the scene and the geometry (see the module docstring).
    ``tol`` [m]: how far a path's start or a first robot may lie from its drop point.
    ``links``: the verifier's links among the placed robots, in ``deployment.placed()``
    order, when the caller has them already (else found here)."""
    where: list[dict] = []
    counts = dict.fromkeys(KINDS, 0)

    def bad(kind: str, **info) -> None:
        counts[kind] += 1
        where.append({"kind": kind, **info})

    ships = np.array([s.position for s in scene.ships], dtype=float).reshape(-1, 3)
    by_id = {r.id: r for r in deployment.robots}
    scale = max(1.0, float(np.max(np.abs(np.array([scene.workspace.min, scene.workspace.max])))))
    eps = 1e-6 * scale
    _ships(deployment, ships, eps, bad)
    _indexes(deployment, bad)
    for r in deployment.robots:
        if r.ship is not None and r.ship >= len(ships):
            bad("references", robot=r.id, problem=f"ship {r.ship} does not exist (the scene has {len(ships)})")
            continue
        for name in ("host", "replaces"):
            other = getattr(r, name)
            if other is not None and other not in by_id:
                bad("references", robot=r.id, problem=f"{name} {other} is no robot of the record")
        if r.host is not None and r.host == r.id:
            bad("references", robot=r.id, problem="its own host")
        if r.t_drop is not None and r.t_arrive is not None and r.t_arrive < r.t_drop:
            bad("times", robot=r.id, problem=f"t_arrive {r.t_arrive:g} s before t_drop {r.t_drop:g} s")
        if r.path and r.ship is not None:
            off = float(np.linalg.norm(np.asarray(r.path[0], dtype=float) - ships[r.ship]))
            if off > tol:
                bad("paths", robot=r.id, problem=f"path starts {off:.3g} m from ship {r.ship}'s drop point")
        if r.index == 1 and r.status == "placed" and r.position is not None \
                and not at_drop_point(r, ships, tol):
            bad("roots", robot=r.id, problem="a first robot (index 1) away from its ship's drop "
                "point: not a root")
    geometry = _edges(deployment, scene, obstacles, eps, links, by_id, bad)
    edges = deployment.edges
    figures = dict(counts, robots=len(deployment.robots), edges_recorded=len(edges),
                   drop_tolerance_m=float(tol), problems=len(where), **geometry)

    def n(count: int, word: str) -> str:
        return f"{count} {word}{'' if count == 1 else 's'}"

    note = (f"{n(len(edges), 'edge')}, {n(len(deployment.ships), 'ship')} and "
            f"{n(len(deployment.robots), 'robot')} agree with the scene and with each other")
    if where:
        note = (f"{len(where)} contradictions (" + ", ".join(f"{v} {k}" for k, v in counts.items() if v)
                + f"); first: {where[0].get('problem')}")
    elif edges and geometry["links_not_recorded"]:
        note += f"; {geometry['links_not_recorded']} links of the geometry not recorded"
    return CheckResult("consistency", "fail" if where else "pass", figures, where, note=note)


def _ships(deployment, ships: np.ndarray, eps: float, bad) -> None:
    """The record's ships against the scene's, and each ship's counts against its robots."""
    if not deployment.ships:
        return
    if len(deployment.ships) != len(ships):
        bad("ships", problem=f"the record has {len(deployment.ships)} ships, the scene {len(ships)}")
    for k, s in enumerate(deployment.ships[:len(ships)]):
        off = float(np.linalg.norm(np.asarray(s.position, dtype=float) - ships[k]))
        if off > eps:
            bad("ships", ship=k, problem=f"ship {k} at {list(s.position)}, the scene's at "
                f"{ships[k].tolist()} ({off:.3g} m apart)")
    listed, out = Counter(), Counter()
    for r in deployment.robots:
        if r.ship is not None:
            listed[r.ship] += 1
            out[r.ship] += r.status != "in_ship"
    for k, s in enumerate(deployment.ships):
        if s.dropped > s.robots:
            bad("ships", ship=k, problem=f"ship {k} dropped {s.dropped} of {s.robots} robots")
        if listed[k] > s.robots:
            bad("ships", ship=k, problem=f"ship {k} carries {s.robots} robots, but the record "
                f"lists {listed[k]} on it")
        if out[k] != s.dropped:
            bad("ships", ship=k, problem=f"ship {k} dropped {s.dropped} robots, but {out[k]} of "
                "its robots are out of the ship")


def _indexes(deployment, bad) -> None:
    """Drop indexes: one robot an index per ship, within what the ship carries."""
    carried = {k: s.robots for k, s in enumerate(deployment.ships)}
    holders: dict[tuple, list[int]] = defaultdict(list)
    for r in deployment.robots:
        if r.index is None:
            continue
        holders[(r.ship, r.index)].append(r.id)
        if r.ship in carried and r.index > carried[r.ship]:
            bad("indexes", robot=r.id, ship=r.ship, problem=f"index {r.index} on ship {r.ship}, "
                f"which carries {carried[r.ship]} robots")
    for (ship, index), ids in holders.items():
        if len(ids) > 1:
            on = "no ship" if ship is None else f"ship {ship}"
            bad("indexes", ship=ship, index=index, robots=ids[:20],
                problem=f"{len(ids)} robots of {on} share index {index} (ids "
                + ", ".join(map(str, ids[:5])) + (" ..." if len(ids) > 5 else "") + ")")


def _edges(deployment, scene, obstacles, eps: float, links: Links | None, by_id: dict, bad) -> dict:
    """Each recorded edge against the links the geometry gives; returns the figures."""
    placed = deployment.placed()
    if links is None:
        links = find_links(np.array([r.position for r in placed], dtype=float).reshape(-1, 3),
                           np.array([r.link_range for r in placed], dtype=float), obstacles)
    ids = [r.id for r in placed]
    geometric = {(ids[a], ids[b]) for a, b in links.edges.tolist()}
    edges = deployment.edges
    recorded = set()
    src, dst, w = [], [], []
    for e in edges:
        ra, rb = by_id.get(int(e[0])), by_id.get(int(e[1]))
        if ra is None or rb is None or ra.position is None or rb.position is None \
                or ra.status != "placed" or rb.status != "placed" or ra.id == rb.id:
            bad("edges", edge=[int(e[0]), int(e[1])], problem="an edge from or to a robot "
                "that is not placed (or to itself)")
            continue
        recorded.add((ra.id, rb.id))
        src.append(ra)
        dst.append(rb)
        w.append(float(e[2]))
    if src:
        pa = np.array([r.position for r in src], dtype=float)
        pb = np.array([r.position for r in dst], dtype=float)
        d = np.linalg.norm(pb - pa, axis=1)
        r_src = np.array([r.link_range for r in src], dtype=float)  # r_c, else r_dc
        outside = np.array([(a.id, b.id) not in geometric for a, b in zip(src, dst)])
        blocked = np.zeros(len(d), dtype=bool)
        if outside.any() and len(scene.obstacles):
            blocked[outside] = obstacles.blocked(pa[outside], pb[outside])
        # Weights are the measured (USBL) range: allow its noise, 6 sigma, at least 1 m.
        slack = max(1.0, 6.0 * float(scene.noise.range_sigma))
        for k in range(len(d)):
            pair = [int(src[k].id), int(dst[k].id)]
            # Not a link of the rule: beyond the source's range, or through rock. A pair
            # within eps of the range is the same link up to rounding, not a lie.
            if outside[k] and d[k] > r_src[k] + eps:
                bad("edges", edge=pair, problem=f"{d[k]:.3f} m apart, beyond the source's "
                    f"{'r_dc' if src[k].r_c is None else 'r_c'} {r_src[k]:g} m")
            elif outside[k] and blocked[k]:
                bad("edges", edge=pair, problem="the segment crosses an obstacle")
            elif abs(w[k] - d[k]) > slack:
                bad("edges", edge=pair, problem=f"weight {w[k]:.3f} m, but the robots are "
                    f"{d[k]:.3f} m apart")
    if not edges and deployment.ships and deployment.status != "external" and geometric:
        bad("edges", problem=f"the record has no edges, but the geometry gives {len(geometric)} "
            f"links among its {len(placed)} placed robots")
    return {"links_geometry": len(geometric), "links_not_recorded": len(geometric - recorded)}
