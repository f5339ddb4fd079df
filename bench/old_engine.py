"""The engine's graph and neighbour search as they were before the scale work, for
``bench/scale.py``'s baseline.

:class:`OldGraph` is the traversable graph of uwcover 0.2 (a full directed search per
question, a full breadth-first search per component question) behind the methods the engine
calls now; :class:`OldGrid` answers every neighbour query with every placed robot (the
all-pairs loop). :func:`old_engine` swaps them into :mod:`uwcover.sim.engine`, together with
the claims of every moving robot for every host and no shortcut for searches that find
nothing, so the same Algorithm 1 runs on the old data structures. Both must give the same
deployment; ``bench/scale.py`` checks it.
"""
from __future__ import annotations

from collections import deque
from contextlib import contextmanager
from unittest import mock

from uwcover.sim import engine, links, placed
from uwcover.sim.policies import view


class OldGraph:
    """uwcover 0.2's ``TraversableGraph``, with the engine's current method names."""

    def __init__(self) -> None:
        self.succ: dict[int, dict[int, float]] = {}
        self.pred: dict[int, dict[int, float]] = {}
        self.marked: set[int] = set()

    def add_node(self, node: int) -> None:
        self.succ.setdefault(node, {})
        self.pred.setdefault(node, {})

    def add_edge(self, src: int, dst: int, weight: float) -> None:
        self.succ[src][dst] = weight
        self.pred[dst][src] = weight

    def remove_node(self, node: int) -> None:
        self.marked.discard(node)
        for dst in self.succ.pop(node, {}):
            del self.pred[dst][node]
        for src in self.pred.pop(node, {}):
            del self.succ[src][node]

    def edges(self) -> list[tuple[int, int, float]]:
        return sorted((s, d, w) for s, out in self.succ.items() for d, w in out.items())

    def search(self, root: int) -> list[tuple[int, int, list[int]]]:
        best: dict[int, tuple[int, float, list[int]]] = {root: (0, 0.0, [root])}
        frontier = [root]
        hops = 0
        while frontier:
            hops += 1
            layer: dict[int, tuple[int, float, list[int]]] = {}
            for node in frontier:
                _, length, path = best[node]
                for nxt, w in self.succ[node].items():
                    if nxt in best:
                        continue
                    cand = (hops, length + w, path + [nxt])
                    if nxt not in layer or cand[1:] < layer[nxt][1:]:
                        layer[nxt] = cand
            best.update(layer)
            frontier = sorted(layer, key=lambda k: (layer[k][1], k))
        order = sorted(best, key=lambda k: (best[k][0], best[k][1], k))
        return [(k, best[k][0], best[k][2]) for k in order]

    def iter_search(self, root: int):
        return iter(self.search(root))

    def hops(self, src: int, dst: int) -> int | None:
        if src == dst:
            return 0
        seen = {src}
        queue = deque([(src, 0)])
        while queue:
            node, h = queue.popleft()
            for nxt in self.succ[node]:
                if nxt == dst:
                    return h + 1
                if nxt not in seen:
                    seen.add(nxt)
                    queue.append((nxt, h + 1))
        return None

    def component(self, node: int) -> set[int]:
        seen = {node}
        stack = [node]
        while stack:
            cur = stack.pop()
            for nxt in (*self.succ[cur], *self.pred[cur]):
                if nxt not in seen:
                    seen.add(nxt)
                    stack.append(nxt)
        return seen

    def component_size(self, node: int) -> int:
        return len(self.component(node))

    def connected(self, a, b) -> bool:
        return a in self.succ and b in self.succ and a in self.component(b)

    def component_id(self, node: int) -> int:
        return min(self.component(node))

    def mark(self, node: int, on: bool = True) -> None:
        if on:
            self.marked.add(node)
        else:
            self.marked.discard(node)

    def marked_reachable(self, root: int) -> set[int]:
        return {n for n, _, _ in self.search(root) if n in self.marked}


class OldGrid:
    """Every placed robot is a candidate neighbour of every robot (the all-pairs loop)."""

    def __init__(self, cell: float, capacity: int = 0):
        self.where: set[int] = set()

    def insert(self, key: int, point, radius: float = 0.0) -> None:
        self.where.add(key)

    def remove(self, key: int) -> None:
        self.where.discard(key)

    def __contains__(self, key: int) -> bool:
        return key in self.where

    def __len__(self) -> int:
        return len(self.where)

    def keys(self) -> list[int]:
        return sorted(self.where)

    def near(self, center, reach: float) -> list[int]:
        return sorted(self.where)


@contextmanager
def old_engine():
    """Inside: :mod:`uwcover.sim.engine` runs on the old graph and neighbour search."""
    with mock.patch.object(engine, "TraversableGraph", OldGraph), \
         mock.patch.object(placed, "HashGrid", OldGrid), \
         mock.patch.object(view, "claims_near", lambda claims, center, r_dc: claims[0]), \
         mock.patch.object(links, "may_merge", lambda graph, ships, robot, near, linked: True), \
         mock.patch.object(view.NetworkView, "any_open", lambda self, root: True):
        yield
