"""GraphsMerged from the components' ship tags (links.add_edges) against the scan of every
ship's group it replaced: the same events, in order, on a run where many ships' graphs meet."""
from __future__ import annotations

import math
from unittest import mock

import numpy as np

from uwcover.events import EdgeAdded, GraphsMerged
from uwcover.scene import parse_scene
from uwcover.sim import engine, links


def scan_add_edges(graph, ships, robot, near, out_ok, in_ok, ranges, emit, t):
    """add_edges as it was: every ship group before the edges, every ship's root after."""
    graph.add_node(robot.id)
    if ships[robot.ship].root == robot.id:
        graph.tag(robot.id, robot.ship)
    if not (out_ok.any() or in_ok.any()):
        return
    before = links.ship_groups(graph, ships) if links.may_merge(graph, ships, robot, near, out_ok | in_ok) else None
    for nb, rng, out, inc in zip(near, ranges, out_ok, in_ok):
        if out:
            graph.add_edge(robot.id, nb.id, float(rng))
            emit(EdgeAdded(t, robot.id, nb.id, float(rng)))
        if inc:
            graph.add_edge(nb.id, robot.id, float(rng))
            emit(EdgeAdded(t, nb.id, robot.id, float(rng)))
    if before is None:
        return
    group = frozenset(s.idx for s in ships if s.root is not None and graph.connected(s.root, robot.id))
    if len(group) > 1 and group not in before:
        emit(GraphsMerged(t, tuple(sorted(group))))


def many_ships(robots: int = 400, seed: int = 1):
    side = math.sqrt(robots * 1900.0)
    k = 4
    ships = [{"name": f"s{i * k + j}", "position": [(i + 0.5) * side / k, (j + 0.5) * side / k, 0.0],
              "robots": robots // (k * k), "manifest": "paper"} for i in range(k) for j in range(k)]
    return parse_scene({"name": "groups", "seed": seed, "dt": 1.0,
                        "workspace": {"min": [0.0, 0.0, 0.0], "max": [side, side, 200.0]},
                        "ships": ships, "sensing": {"scheme": "rotation", "steps": 18},
                        "noise": {"placement_sigma": 1.0}, "policy": {"frontier": "first"}})


def events_of(scene):
    out = []
    dep = engine.run(scene, lambda e: out.append(e) if isinstance(e, (GraphsMerged, EdgeAdded)) else None)
    return dep, [(type(e).__name__, e.t, getattr(e, "ships", None)) for e in out]


def test_merges_from_tags_are_the_merges_from_scanning_every_ship():
    scene = many_ships()
    dep, tagged = events_of(scene)
    with mock.patch.object(engine, "add_edges", scan_add_edges):
        ref, scanned = events_of(scene)
    merges = [e for e in tagged if e[0] == "GraphsMerged"]
    assert len(merges) >= 3  # the scene does merge ships' graphs
    assert tagged == scanned
    assert dep.to_json() == ref.to_json()


def test_component_tags_follow_unions_and_removals():
    from uwcover.algorithm.graph import TraversableGraph

    rng = np.random.default_rng(0)
    g = TraversableGraph()
    tags = {}
    for node in range(60):
        g.add_node(node)
        if node % 7 == 0:
            g.tag(node, node // 7)
            tags[node] = node // 7
    for _ in range(50):
        a, b = (int(x) for x in rng.integers(60, size=2))
        if a in g.succ and b in g.succ:
            g.add_edge(a, b, 1.0)
        if rng.random() < 0.1:
            gone = int(rng.integers(60))
            if gone in g.succ:
                g.remove_node(gone)
                tags.pop(gone, None)
        for node in rng.choice(60, size=5):
            node = int(node)
            if node in g.succ:
                want = frozenset(tags[m] for m in g.component(node) if m in tags)
                assert g.component_tags(node) == want
