"""The traversable graph I (Section 2.2): placed robots, directed edges i -> j when L(i, j) is
safe and ||n_i - n_j|| <= r_i^dc, weighted by the USBL range. One graph holds every ship's
robots; I^s is what the directed search from ship s's first robot reaches, so two ships'
graphs "merge" exactly when an edge joins their components.

The undirected components (who hears a broadcast, which ships' graphs have merged) are kept
in a union-find as edges arrive. Which nodes each root reaches by directed edges is kept too,
as one bit per root in every node, and with it the *marked* nodes each root reaches (the
engine marks the robots with an open frontierPoint), so a search that would find nothing is
answered without running it. Removing a node (a robot breaks) drops both; the next question
rebuilds them from the edges. The directed search runs layer by layer and can stop at the
first node its caller wants.
"""
from __future__ import annotations

from collections import deque
from typing import Iterator

from uwcover.tol import length_bin


class Components:
    """Union-find over node ids: the undirected components of a graph that only grows, each
    with the tags of its nodes (:meth:`tag`), merged as components join."""

    def __init__(self) -> None:
        self.parent: dict[int, int] = {}
        self.size: dict[int, int] = {}
        self.tags: dict[int, set[int]] = {}  # component representative -> its nodes' tags

    def add(self, node: int) -> None:
        if node not in self.parent:
            self.parent[node] = node
            self.size[node] = 1

    def find(self, node: int) -> int:
        parent = self.parent
        root = node
        while parent[root] != root:
            root = parent[root]
        while parent[node] != root:  # path compression
            parent[node], node = root, parent[node]
        return root

    def union(self, a: int, b: int) -> None:
        ra, rb = self.find(a), self.find(b)
        if ra == rb:
            return
        if self.size[ra] < self.size[rb]:
            ra, rb = rb, ra
        self.parent[rb] = ra
        self.size[ra] += self.size.pop(rb)
        moved = self.tags.pop(rb, None)
        if moved:
            kept = self.tags.setdefault(ra, set())
            if len(kept) < len(moved):  # the smaller set into the larger
                kept, moved = moved, kept
                self.tags[ra] = kept
            kept |= moved

    def tag(self, node: int, tag: int) -> None:
        """Add ``tag`` to the tags of ``node``'s component."""
        self.tags.setdefault(self.find(node), set()).add(tag)

    def tags_of(self, node: int) -> frozenset[int]:
        """The tags of ``node``'s component."""
        return frozenset(self.tags.get(self.find(node), ()))


class TraversableGraph:
    """Directed weighted graph over robot ids."""

    def __init__(self) -> None:
        self.succ: dict[int, dict[int, float]] = {}
        self.pred: dict[int, dict[int, float]] = {}
        self._components: Components | None = Components()  # None: rebuild on next use
        self._tags: dict[int, int] = {}      # node -> its tag (a ship's first robot: the ship)
        self.marked: set[int] = set()
        self._reach: dict[int, int] = {}     # node -> bits of the roots that reach it
        self._bit: dict[int, int] = {}       # root -> its bit
        self._hit: list[set[int]] = []       # bit -> marked nodes its root reaches

    def add_node(self, node: int) -> None:
        self.succ.setdefault(node, {})
        self.pred.setdefault(node, {})
        if self._components is not None:
            self._components.add(node)

    def add_edge(self, src: int, dst: int, weight: float) -> None:
        self.succ[src][dst] = weight
        self.pred[dst][src] = weight
        if self._components is not None:
            self._components.union(src, dst)
        if self._bit:
            reach = self._reach
            bits = reach.get(src, 0) & ~reach.get(dst, 0)
            if bits:
                self._spread(dst, bits)

    def remove_node(self, node: int) -> None:
        self._components = None
        self._tags.pop(node, None)
        self.marked.discard(node)
        self._reach, self._bit, self._hit = {}, {}, []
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
        return list(self.iter_search(root))

    def iter_search(self, root: int) -> Iterator[tuple[int, int, list[int]]]:
        """:meth:`search` one hop layer at a time: a caller that stops at the first node it
        wants pays only for the layers up to it."""
        best: dict[int, tuple[int, float, list[int]]] = {root: (0, 0.0, [root])}
        yield root, 0, [root]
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
                    # The shorter path [m] wins; at equal lengths (one tie bin), the smaller
                    # list of ids.
                    new, old = length + w, layer.get(nxt)
                    if old is None or (length_bin(new), path + [nxt]) < (length_bin(old[1]), old[2]):
                        layer[nxt] = (hops, new, path + [nxt])
            best.update(layer)
            frontier = sorted(layer, key=lambda k: (length_bin(layer[k][1]), k))
            for k in frontier:
                yield k, hops, layer[k][2]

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

    def components(self) -> Components:
        """The union-find of the undirected components, rebuilt after a removal."""
        if self._components is None:
            uf = Components()
            for node in self.succ:
                uf.add(node)
            for src, out in self.succ.items():
                for dst in out:
                    uf.union(src, dst)
            for node, tag in self._tags.items():
                uf.tag(node, tag)
            self._components = uf
        return self._components

    def tag(self, node: int, tag: int) -> None:
        """Tag ``node`` (a node of the graph) with ``tag`` until it is removed:
        :meth:`component_tags` answers from the tags."""
        self._tags[node] = tag
        if self._components is not None:
            self._components.tag(node, tag)

    def component_tags(self, node: int) -> frozenset[int]:
        """The tags of the nodes joined to ``node`` by edges in either direction:
        ``{tag of m for m in self.component(node)}``, from the union-find."""
        return self.components().tags_of(node)

    def component_size(self, node: int) -> int:
        """``len(self.component(node))``, from the union-find."""
        uf = self.components()
        return uf.size[uf.find(node)]

    def connected(self, a: int | None, b: int | None) -> bool:
        """Whether both are nodes and one edge path (either direction) joins them:
        ``a in self.component(b)``."""
        if a not in self.succ or b not in self.succ:
            return False
        uf = self.components()
        return uf.find(a) == uf.find(b)

    def component_id(self, node: int) -> int:
        """A node standing for ``node``'s component until the graph next changes."""
        return self.components().find(node)

    # ---- directed reach from roots, and the marked nodes it holds ------------------------

    def mark(self, node: int, on: bool = True) -> None:
        """Mark (or unmark) ``node``; :meth:`marked_reachable` answers from the marks."""
        if on == (node in self.marked):
            return
        if on:
            self.marked.add(node)
        else:
            self.marked.discard(node)
        for bit in _bits(self._reach.get(node, 0)):
            if on:
                self._hit[bit].add(node)
            else:
                self._hit[bit].discard(node)

    def marked_reachable(self, root: int) -> set[int]:
        """The marked nodes the directed search from ``root`` reaches (``root`` included)."""
        bit = self._bit.get(root)
        if bit is None:
            bit = self._bit[root] = len(self._hit)
            self._hit.append(set())
            self._spread(root, 1 << bit)
        return self._hit[bit]

    def reaches(self, root: int, node: int) -> bool:
        """Whether a directed path leads from ``root`` to ``node``."""
        self.marked_reachable(root)
        return bool(self._reach.get(node, 0) >> self._bit[root] & 1)

    def root_bit(self, root: int) -> int | None:
        """The bit :meth:`marked_reachable` gave ``root``, or ``None`` while it has none (never
        asked since the graph was built or a node was removed)."""
        return self._bit.get(root)

    def reach_mask(self, node: int) -> int:
        """The bits (:meth:`root_bit`) of the roots with a bit that reach ``node`` by directed
        edges: ``reach_mask(n) >> root_bit(r) & 1 == reaches(r, n)`` for every such root."""
        return self._reach.get(node, 0)

    def _spread(self, node: int, bits: int) -> None:
        """The roots of ``bits`` now reach ``node``: mark what they reach through it."""
        reach, succ, marked, hit = self._reach, self.succ, self.marked, self._hit
        stack = [(node, bits)]
        while stack:
            cur, b = stack.pop()
            have = reach.get(cur, 0)
            add = b & ~have
            if not add:
                continue
            reach[cur] = have | add
            if cur in marked:
                for bit in _bits(add):
                    hit[bit].add(cur)
            for nxt in succ.get(cur, ()):
                if add & ~reach.get(nxt, 0):
                    stack.append((nxt, add))


def _bits(mask: int) -> Iterator[int]:
    """The positions of the set bits of ``mask``."""
    while mask:
        low = mask & -mask
        yield low.bit_length() - 1
        mask ^= low
