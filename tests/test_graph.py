"""uwcover/algorithm/graph.py: the traversable graph's directed search, hops and node removal."""
from __future__ import annotations

from uwcover.algorithm.graph import TraversableGraph


def _graph(edges):
    g = TraversableGraph()
    for node in {e[0] for e in edges} | {e[1] for e in edges}:
        g.add_node(node)
    for s, d, w in edges:
        g.add_edge(s, d, w)
    return g


def test_directed_search_orders_by_hops_then_length():
    # 0 -> 1 -> 3 (10 + 10) and 0 -> 2 -> 3 (5 + 5): 3 is reached through 2.
    g = _graph([(0, 1, 10.0), (1, 3, 10.0), (0, 2, 5.0), (2, 3, 5.0), (3, 4, 1.0)])
    order = g.search(0)
    assert [n for n, _, _ in order] == [0, 2, 1, 3, 4]
    assert dict((n, (h, p)) for n, h, p in order)[4] == (3, [0, 2, 3, 4])


def test_search_follows_edge_direction():
    g = _graph([(0, 1, 1.0), (2, 1, 1.0)])
    assert [n for n, _, _ in g.search(0)] == [0, 1]
    assert g.hops(1, 0) is None and g.hops(0, 1) == 1
    assert g.component(0) == {0, 1, 2}


def test_remove_node_drops_its_edges():
    g = _graph([(0, 1, 1.0), (1, 2, 1.0), (2, 0, 1.0)])
    g.remove_node(1)
    assert g.edges() == [(2, 0, 1.0)]
    assert g.hops(0, 2) is None
