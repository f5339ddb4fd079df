"""The traversable graph I (Section 2.2): placed robots, directed edges i -> j when L(i, j) is
safe and ||n_i - n_j|| <= r_i^dc, weighted by the USBL range. One graph holds every ship's
robots; I^s is what the directed search from ship s's first robot reaches, so two ships'
graphs "merge" exactly when an edge joins their components."""
from __future__ import annotations

from collections import deque


class TraversableGraph:
    """Directed weighted graph over robot ids."""

    def __init__(self) -> None:
        self.succ: dict[int, dict[int, float]] = {}
        self.pred: dict[int, dict[int, float]] = {}

    def add_node(self, node: int) -> None:
        self.succ.setdefault(node, {})
        self.pred.setdefault(node, {})

    def add_edge(self, src: int, dst: int, weight: float) -> None:
        self.succ[src][dst] = weight
        self.pred[dst][src] = weight

    def remove_node(self, node: int) -> None:
        for dst in self.succ.pop(node, {}):
            del self.pred[dst][node]
        for src in self.pred.pop(node, {}):
            del self.succ[src][node]

    def edges(self) -> list[tuple[int, int, float]]:
        """All edges ``(src, dst, weight)`` sorted by (src, dst)."""
        return sorted((s, d, w) for s, out in self.succ.items() for d, w in out.items())

    def search(self, root: int) -> list[tuple[int, int, list[int]]]:
        """Directed breadth-first search from ``root``: every reachable node as
        ``(node, hops, path root..node)`` in order of hops, then path length [m], then id."""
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

    def hops(self, src: int, dst: int) -> int | None:
        """Fewest directed hops from ``src`` to ``dst``, or ``None`` when unreachable."""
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
        """Nodes joined to ``node`` by edges in either direction (who hears a broadcast)."""
        seen = {node}
        stack = [node]
        while stack:
            cur = stack.pop()
            for nxt in (*self.succ[cur], *self.pred[cur]):
                if nxt not in seen:
                    seen.add(nxt)
                    stack.append(nxt)
        return seen
