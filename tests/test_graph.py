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


def _random_graph(rng, n=40, m=120):
    g = TraversableGraph()
    for node in range(n):
        g.add_node(node)
    edges = []
    for _ in range(m):
        s, d = (int(x) for x in rng.choice(n, size=2, replace=False))
        w = float(rng.integers(1, 4))  # few distinct weights: ties in length happen
        edges.append((s, d, w))
    return g, edges


def _brute_reach(g, root):
    return {n for n, _, _ in g.search(root)}


def test_incremental_components_reach_and_marks_match_brute_force():
    import numpy as np

    rng = np.random.default_rng(3)
    g, edges = _random_graph(rng)
    roots = [0, 5, 9]
    for node in range(0, 40, 3):
        g.mark(node)
    for k, (s, d, w) in enumerate(edges):
        if s not in g.succ or d not in g.succ:
            continue  # an end broke
        g.add_edge(s, d, w)
        if k % 7 == 0:
            g.mark(s, k % 2 == 0)
        if k % 10 == 0 and k:
            g.remove_node(int(rng.integers(40)))  # a robot breaks: rebuilt on the next question
        for root in roots:
            if root not in g.succ:
                continue
            assert g.marked_reachable(root) == _brute_reach(g, root) & g.marked
        for node in list(g.succ)[::5]:
            comp = g.component(node)
            assert g.component_size(node) == len(comp)
            assert all(g.connected(node, other) == (other in comp) for other in g.succ)


def test_lazy_search_yields_the_full_search_in_order():
    import numpy as np

    rng = np.random.default_rng(5)
    g, edges = _random_graph(rng, n=30, m=90)
    for s, d, w in edges:
        g.add_edge(s, d, w)
    for root in range(0, 30, 4):
        assert list(g.iter_search(root)) == g.search(root)


def test_reach_masks_name_exactly_the_roots_that_reach_a_node():
    # what the engine wakes a waiting ship by: bit r of reach_mask(n) == reaches(root r, n),
    # as edges arrive after the bits were given, and no bit (None) after a removal
    import numpy as np

    rng = np.random.default_rng(11)
    g, edges = _random_graph(rng)
    roots = [0, 5, 9, 17]
    for k, (s, d, w) in enumerate(edges):
        if s not in g.succ or d not in g.succ:
            continue
        g.add_edge(s, d, w)
        if k == 60:
            g.remove_node(23)
            assert all(g.root_bit(root) is None for root in roots)
        if k % 4:
            continue
        for root in roots:
            if root in g.succ:
                g.marked_reachable(root)  # gives the root its bit
        bits = {root: g.root_bit(root) for root in roots if root in g.succ}
        assert len(set(bits.values())) == len(bits) and None not in bits.values()
        for root, bit in bits.items():
            reach = _brute_reach(g, root)
            for node in g.succ:
                assert bool(g.reach_mask(node) >> bit & 1) == (node in reach), (root, node)
