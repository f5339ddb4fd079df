"""Links between robots (assumption A1) and the directed edges of the traversable graph I they
make: who hears whom is physics, so true positions decide; what a robot knows of its
neighbours comes from its USBL fixes."""
from __future__ import annotations

from typing import Callable

import numpy as np

from uwcover.algorithm.graph import TraversableGraph
from uwcover.events import EdgeAdded, Event, GraphsMerged
from uwcover.sim.sensors import Sensors
from uwcover.sim.state import FixLog, Robot, Ship


def links(robot: Robot, candidates: list[Robot], line_of_sight: Callable[[np.ndarray, np.ndarray], np.ndarray]
          ) -> tuple[list[Robot], np.ndarray, np.ndarray]:
    """Of ``candidates`` (placed robots), those whose sensing spheres (r_d) or link spheres
    (r_c) overlap ``robot``'s, and whether each link exists: ``out_ok[j]`` robot -> near[j],
    ``in_ok[j]`` near[j] -> robot. A link i -> j needs ||n_i - n_j|| <= r_c of i and a clear
    segment (assumption A1; the verifier's rule too); r_c is already capped where the
    scene's acoustic budget closes no farther (:func:`~uwcover.algorithm.acoustics.capped_link_range`),
    so every link made here closes it. In the paper's mode both ranges are r_dc."""
    near = [r for r in candidates if r.id != robot.id and
            np.linalg.norm(r.pos - robot.pos) < max(r.r_d + robot.r_d, r.r_c + robot.r_c)]
    if not near:
        return near, np.zeros(0, dtype=bool), np.zeros(0, dtype=bool)
    pos = np.array([nb.pos for nb in near])
    dist = np.linalg.norm(pos - robot.pos, axis=1)
    clear = line_of_sight(np.broadcast_to(robot.pos, pos.shape), pos)
    radii = np.array([nb.r_c for nb in near])
    return near, clear & (dist <= robot.r_c), clear & (dist <= radii)


def known_neighbours(robot: Robot, near: list[Robot], linked: np.ndarray, sensors: Sensors,
                     fixes: FixLog) -> tuple[list[Robot], np.ndarray]:
    """Where ``robot`` knows the overlapping robots to be, in its own frame: linked ones from
    its USBL fix (drawn here, logged in ``fixes``; assumption A1 needs a link), the others
    from their localized positions, which every robot's arrival broadcast and the ships
    relay (the ships talk over radio at the surface). -> (robots, ``(k, 3)`` relative
    positions [m])."""
    rel = []
    for nb, link in zip(near, linked):
        if link:
            fix, slant, elevation = sensors.usbl_fix(nb.pos, robot.pos)
            fixes.add(robot.id, nb.id, fix, slant, elevation)
            rel.append(fix)
        else:
            rel.append(nb.est - robot.est)
    return list(near), np.array(rel, dtype=float).reshape(-1, 3)


def add_edges(graph: TraversableGraph, ships: list[Ship], robot: Robot, near: list[Robot],
              out_ok: np.ndarray, in_ok: np.ndarray, ranges: np.ndarray,
              emit: Callable[[Event], None], t: float) -> None:
    """Directed edges of I, weighted by the measured range [m]; a
    :class:`~uwcover.events.GraphsMerged` when they join ships' graphs that were apart."""
    graph.add_node(robot.id)
    if ships[robot.ship].root == robot.id:  # the components know their ships by first robot
        graph.tag(robot.id, robot.ship)
    if not (out_ok.any() or in_ok.any()):
        return
    before = None
    if may_merge(graph, ships, robot, near, out_ok | in_ok):
        # The ship groups the new edges join: those of robot's component and of its linked
        # neighbours'. The new group is their union, which was a group before only when at
        # most one of them held ships (the groups of components are disjoint): comparing with
        # these is comparing with every ship group (ship_groups), without looking at every ship.
        joined = {graph.component_id(robot.id)} | {graph.component_id(near[j].id)
                                                   for j in np.flatnonzero(out_ok | in_ok)}
        before = {g for g in (graph.component_tags(c) for c in joined) if g}
    for nb, rng, out, inc in zip(near, ranges, out_ok, in_ok):
        if out:
            graph.add_edge(robot.id, nb.id, float(rng))
            emit(EdgeAdded(t, robot.id, nb.id, float(rng)))
        if inc:
            graph.add_edge(nb.id, robot.id, float(rng))
            emit(EdgeAdded(t, nb.id, robot.id, float(rng)))
    if before is None:
        return
    group = graph.component_tags(robot.id)  # the ships whose first robots it now shares a component with
    if len(group) > 1 and group not in before:
        emit(GraphsMerged(t, tuple(sorted(group))))


def may_merge(graph: TraversableGraph, ships: list[Ship], robot: Robot, near: list[Robot],
              linked: np.ndarray) -> bool:
    """Whether ``robot``'s new links can join two ships' graphs. A robot that is no ship's
    first robot and links into one component only joins that component's group, which is a
    group already."""
    if ships[robot.ship].root == robot.id:
        return True
    return len({graph.component_id(near[j].id) for j in np.flatnonzero(linked)}) > 1


def ship_groups(graph: TraversableGraph, ships: list[Ship]) -> set[frozenset[int]]:
    """The ships whose first robots share a component of I, as groups of ship indices."""
    by_component: dict[int, set[int]] = {}
    for s in ships:
        if s.root is not None and s.root in graph.succ:
            by_component.setdefault(graph.component_id(s.root), set()).add(s.idx)
    return {frozenset(g) for g in by_component.values()}


def orphans(graph: TraversableGraph, ships: list[Ship], robots: list[Robot], placed: list[Robot]) -> list[int]:
    """Ids of the ``placed`` robots no ship's first robot (placed) reaches by directed edges."""
    reached = set()
    for ship in ships:
        if ship.root is not None and robots[ship.root].status == "placed":
            reached.update(node for node, _, _ in graph.search(ship.root))
    return [r.id for r in placed if r.id not in reached]
