"""Robot positions joined only where a robot passes: the body's flood on the finest sub-boxes.

:mod:`verify.reach` decides per voxel whether it is a *robot position* (some sample of it has
clearance at least the erosion radius ``t``). Joining 26-neighbouring positions voxel by
voxel lets the flood through a wall thinner than a voxel: a knife-edge ridge of a seabed cuts
a voxel with open water on both sides, both halves count as the voxel, and the flood steps
from one side to the other. Water sealed from every robot (a fjord whose only way in is a
slit a few centimetres wide) was then called reachable and failed the verdict however many
robots were sent.

Here the flood runs on the *leaves*: the sub-boxes of :data:`PIECE_LEVELS` halvings (one
fewer than the body test's, ``L = 2^PIECE_LEVELS`` per voxel edge: 0.25 m at 1 m voxels, half
diagonal ``rho_P`` twice the body test's ``rho_L``). A leaf of a robot position is *open* when
its centre has clearance at least ``t_P = t - rho_L = b - rho_P`` (:func:`piece_radius`; or a
box holding it is open throughout by the Lipschitz bound). Open leaves are joined when they
are 26-neighbours on the lattice of all leaves, across voxel faces, edges and corners as well
as inside a voxel. Both directions of the rule hold:

- *It seals no passage a robot travels.* Along a path of the robot's centre that keeps
  clearance ``b``, each point lies in a robot position (the body test's guarantee) and in a
  leaf of it whose centre is within ``rho_P`` of the point, so that leaf is open; the leaves
  the path crosses step to 26-neighbours: one chain of open leaves.
- *It crosses no wall.* Two 26-neighbouring open leaves' centres are at most ``2 rho_P``
  apart and each has clearance at least ``t_P``, so every point of the segment between them
  has clearance at least ``t_P - rho_P`` (0.07 m at 1 m voxels with a 0.5 m body): a chain of
  open leaves is a path through the water. Slits are still sealed by the body test (a voxel
  with no point at ``t`` is no robot position and holds no leaf of the flood).

A robot position always holds an open leaf when its body test passed on a sub-box of
:data:`verify.reach.BODY_LEVELS` or ``BODY_LEVELS - 1`` halvings (the leaf holding that
sample is within ``rho_L`` of it); one that passed only on its centre or a coarser sample and
holds none (very rare: a clearance peak just above ``t``) is no robot position.
(Leaves of the body test's own size would be tighter still, at about four times the
distance queries: 2.6 M against 0.3 M on a 20-layer slab of the seabed.)

Most voxels need no leaves: a voxel open throughout (its centre's clearance less the spread of
its leaf centres is at least ``t_P``) or one only the sea surface limits (no obstacle's box
near it: its open leaves are those deeper than ``t_P``, the same in every voxel of its layer)
is one node, and such voxels are joined voxel by voxel as before (two of them that touch
share open leaves across the touching boundary). Only the positions near rock that are
neither (*partial* voxels) keep their leaves, labelled into the pieces they hold.

A slab (:func:`slab_body`) is worked on its own: its pieces are the components of its nodes,
and its first and last layers are kept as pieces (whole voxels) and leaves (partial voxels on
the face), which :func:`face_joins` joins across the slab face at the leaf level. So the
slabs give the whole grid's components, in any process.
"""
from __future__ import annotations

from dataclasses import dataclass
from itertools import product

import numpy as np
from scipy import ndimage, sparse
from scipy.sparse import csgraph

from uwcover_verify.holes import label
from uwcover_verify.reach import BODY_LEVELS, SEA_SURFACE_Z, _sub_offsets, body_fits, clearance, near_boxes

#: Halvings of a voxel into the leaves the flood joins: one fewer than the body test's, so
#: a leaf's half diagonal is twice the body test's finest (0.22 m at 1 m voxels).
PIECE_LEVELS = BODY_LEVELS - 1
#: Leaves per voxel edge.
LEAVES = 2 ** PIECE_LEVELS
#: Voxel pairs whose leaves are compared at once (about 4 kB each, twice).
PAIR_CHUNK = 1 << 13
_STRUCTURE = np.ones((3, 3, 3), dtype=bool)


def leaf_open(obstacles, centres: np.ndarray, spacing, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The open leaves of the voxels of edges ``spacing (3,)`` [m] centred at ``centres (n, 3)``
    [m], erosion radius ``t`` [m] (module docstring). Returns ``full (n,) bool`` (every leaf
    open), ``part (m,) int64`` (the voxels not decided whole, indices into ``centres``) and
    ``leaves (m, L, L, L) bool`` (their open leaves, indexed x, y, z). A voxel neither full nor
    holding an open leaf among ``leaves`` holds none. Each row depends on that voxel alone.

    A leaf is open when its centre is at least ``t`` below the surface (exact, per leaf) and
    at least ``t`` from every obstacle (less float32's slack, the side that seals nothing).
    The distances are searched box by box, level by level, and pruned exactly: distance is
    1-Lipschitz, so a box whose centre is ``d`` from rock has every leaf centre at least
    ``d - r`` and at most ``d + r`` from it (``r`` the farthest leaf centre's offset)."""
    centres = np.asarray(centres, dtype=np.float64).reshape(-1, 3)
    spacing = np.asarray(spacing, dtype=np.float64)
    slack = obstacles.cull_slack if len(obstacles) else 0.0
    leaf = spacing / LEAVES

    def spread(level: int) -> float:
        """The farthest leaf centre of a box of ``level`` from the box's centre [m]."""
        return float(np.linalg.norm(0.5 * ((LEAVES >> level) - 1) * leaf))

    # The surface's rule, exact: leaf l along z of each voxel.
    zok = depth_leaves(centres[:, 2], float(spacing[2]), t, slack)     # (n, L)
    r = spread(0)
    d = clearance(obstacles, centres, t + r, surface=False)
    rock_free = d - r >= t - slack                     # every leaf far enough from rock
    full = rock_free & zok.all(axis=1)
    part = np.flatnonzero(~full & zok.any(axis=1) & (d + r >= t - 2 * slack))
    leaves = np.zeros((len(part), LEAVES, LEAVES, LEAVES), dtype=bool)
    leaves[rock_free[part]] = True                     # the surface alone limits these
    search = np.flatnonzero(~rock_free[part])
    owner = search
    corner = np.zeros((len(search), 3), dtype=np.int64)    # the box's first leaf, per axis
    pts = centres[part[search]]
    for level in range(1, PIECE_LEVELS + 1):
        if not len(owner):
            break
        sub = _sub_offsets(spacing, level)
        size = LEAVES >> level                              # leaves per edge of these boxes
        owner = np.repeat(owner, 8)
        corner = (corner[:, None, :] + (sub > 0).astype(np.int64)[None] * size).reshape(-1, 3)
        pts = (pts[:, None, :] + sub[None]).reshape(-1, 3)
        # Boxes all of whose leaves the surface closes need no distance.
        deep = zok[part[owner]][np.arange(len(owner))[:, None], corner[:, 2:3] + np.arange(size)[None]].any(axis=1)
        owner, corner, pts = owner[deep], corner[deep], pts[deep]
        r = spread(level)
        d = clearance(obstacles, pts, t + r, surface=False)
        if level == PIECE_LEVELS:
            ok = d >= t - slack
            leaves[owner[ok], corner[ok, 0], corner[ok, 1], corner[ok, 2]] = True
            break
        whole = d - r >= t - slack
        if whole.any():
            block = np.array(list(product(range(size), repeat=3)), dtype=np.int64)
            at = (corner[whole][:, None, :] + block[None]).reshape(-1, 3)
            leaves[np.repeat(owner[whole], len(block)), at[:, 0], at[:, 1], at[:, 2]] = True
        live = ~whole & (d + r >= t - 2 * slack)
        owner, corner, pts = owner[live], corner[live], pts[live]
    leaves &= zok[part][:, None, None, :]
    return full, part, leaves


def depth_leaves(z: np.ndarray, dz: float, t: float, slack: float = 0.0) -> np.ndarray:
    """The surface's rule for the leaves along z: ``z (n,)`` [m] the centres of voxels (of
    layers), ``dz`` [m] their height -> ``(n, L) bool``, leaf ``l`` along z open when its
    centre is at least ``t`` below the surface (less ``slack``, as :func:`leaf_open`). A voxel
    only the surface limits has exactly these leaves open in every column."""
    z = np.asarray(z, dtype=np.float64).reshape(-1)
    at = z[:, None] - 0.5 * dz + (np.arange(LEAVES) + 0.5) * (dz / LEAVES)
    return (at - SEA_SURFACE_Z) >= t - slack


def _label_leaves(leaves: np.ndarray) -> tuple[np.ndarray, int]:
    """Each voxel's open leaves in 26-connected pieces, numbered over all of them:
    ``(m, L, L, L) bool -> ((m, L, L, L) int32, 0 closed; pieces)``."""
    m = len(leaves)
    if not m:
        return np.zeros(leaves.shape, dtype=np.int32), 0
    # A closed layer after each voxel keeps the voxels apart in one labelling.
    pad = np.zeros((m, LEAVES + 1, LEAVES, LEAVES), dtype=bool)
    pad[:, :LEAVES] = leaves
    lab, k = ndimage.label(pad.reshape(m * (LEAVES + 1), LEAVES, LEAVES), structure=_STRUCTURE,
                           output=np.int32)
    return lab.reshape(m, LEAVES + 1, LEAVES, LEAVES)[:, :LEAVES].copy(), int(k)


def _leaf_pairs(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Pairs of node ids whose leaves are 26-neighbours across a shared boundary: ``a``, ``b``
    ``(P, L, ..., L)`` int, the boundary leaves of the two voxels of each pair, the fixed axes
    already taken out (0 to 2 axes of L left, the same in both), 0 for closed. Leaf ``i`` of
    ``a`` meets leaf ``i + s`` of ``b`` for every shift ``s`` in {-1, 0, 1} per axis left.
    ``(k, 2) int64``, each pair once."""
    free = a.ndim - 1
    width = int(max(a.max(initial=0), b.max(initial=0))) + 1
    keys = []
    for shift in product((-1, 0, 1), repeat=free):
        sa = (slice(None),) + tuple(slice(max(0, -s), LEAVES - max(0, s)) for s in shift)
        sb = (slice(None),) + tuple(slice(max(0, s), LEAVES - max(0, -s)) for s in shift)
        x, y = a[sa], b[sb]
        both = (x > 0) & (y > 0)
        if both.any():
            keys.append(np.unique(x[both].astype(np.int64) * width + y[both]))
    if not keys:
        return np.zeros((0, 2), dtype=np.int64)
    key = np.unique(np.concatenate(keys))
    return np.stack([key // width, key % width], axis=1)


def _boundary(d: tuple[int, ...], side: int) -> tuple:
    """The index of the leaves of a voxel on its boundary toward its neighbour at offset
    ``d`` (``side`` +1) or of that neighbour toward it (-1): the last leaf along an axis
    where the step is +1, the first where it is -1, all of them where it is 0."""
    return tuple(slice(None) if s == 0 else (LEAVES - 1 if s * side > 0 else 0) for s in d)


@dataclass
class Face:
    """A slab's first or last layer for the joins across the face: ``whole (ny, nz)`` the
    slab piece + 1 of each voxel that is one node (0: none or partial), and the partial
    voxels on it, ``jk (h, 2) int64`` with their leaves on the face ``leaves (h, L, L)``
    (piece + 1, 0 closed; indexed y, z)."""

    whole: np.ndarray
    jk: np.ndarray
    leaves: np.ndarray


@dataclass
class SlabBody:
    """One slab's robot positions in pieces (:func:`slab_body`): ``n`` pieces; ``whole`` the
    one-node voxels, packed (``numpy.packbits`` along z), labelled by
    :func:`verify.holes.label` into labels whose pieces are ``whole_piece (w,)``; the
    partial voxels' slab-flat indices ``part_flat (q,)`` with a piece they hold
    ``part_piece (q,)`` (one row per piece a voxel holds); the two faces."""

    n: int
    whole: np.ndarray
    whole_piece: np.ndarray
    part_flat: np.ndarray
    part_piece: np.ndarray
    head: Face
    tail: Face
    voxels: int                    # robot positions on the slab
    whole_counts: np.ndarray       # (n,) int64: each piece's one-node voxels

    def positions(self, shape: tuple[int, int, int]) -> np.ndarray:
        """The slab's robot positions, ``shape`` bool."""
        out = np.unpackbits(self.whole, axis=2, count=shape[2]).astype(bool)
        out.reshape(-1)[self.part_flat] = True
        return out

    def pieces_of(self, shape: tuple[int, int, int], keep: np.ndarray) -> np.ndarray:
        """The voxels of the pieces ``keep (n,) bool`` marks, ``shape`` bool."""
        whole = np.unpackbits(self.whole, axis=2, count=shape[2]).astype(bool)
        lab, k = label(whole)
        ok = np.zeros(k + 1, dtype=bool)
        ok[1:] = keep[self.whole_piece]
        out = ok[lab]
        out.reshape(-1)[self.part_flat[keep[self.part_piece]]] = True
        return out


def piece_radius(t: float, spacing) -> float:
    """The clearance [m] a leaf's centre needs to be open: the erosion radius ``t`` of the
    body test less the half diagonal of its finest sub-box (``b - rho_{L-1}``, module
    docstring)."""
    rho = 0.5 * float(np.linalg.norm(np.asarray(spacing, dtype=float))) / 2 ** BODY_LEVELS
    return max(0.0, float(t) - rho)


def _kinds(win, obstacles, free: np.ndarray, t: float):
    """Each voxel of ``win`` as :func:`slab_body` sees it: ``kind`` (``free.shape`` int8: 0 no
    robot position, 1 one node, 2 partial), the partial voxels' flat indices ``(m,)``
    ascending with their open leaves ``(m, L, L, L)``, and the surface's leaves by layer
    (:func:`depth_leaves`)."""
    spacing = np.asarray(win.spacing, dtype=np.float64)
    shape = free.shape
    rho = 0.5 * float(np.linalg.norm(spacing))
    slack = obstacles.cull_slack if len(obstacles) else 0.0
    tp = piece_radius(t, spacing)
    zcol = depth_leaves(win.axis(2), float(spacing[2]), tp, slack)    # (nz, L)
    # The body test where rock or the surface may decide it (verify.reach.robot_positions'
    # rule); elsewhere the voxel passes on its depth alone.
    deep = (win.axis(2) - SEA_SURFACE_Z) >= t - slack
    near = near_boxes(win, obstacles, t + rho)
    test = free & (near | ~deep[None, None, :])
    kind = np.zeros(shape, dtype=np.int8)
    kind[free & ~test] = 1
    flat = np.flatnonzero(test)
    pflat = np.zeros(0, dtype=np.int64)
    leaves = np.zeros((0, LEAVES, LEAVES, LEAVES), dtype=bool)
    if len(flat):
        i, j, k = np.unravel_index(flat, shape)
        pts = np.stack([win.axis(0)[i], win.axis(1)[j], win.axis(2)[k]], axis=1)
        fits = body_fits(obstacles, pts, spacing, t)
        flat, pts, k = flat[fits], pts[fits], k[fits]
        # Positions no obstacle's box is near: the surface alone limits their leaves.
        alone = ~near.reshape(-1)[flat]
        kind.reshape(-1)[flat[alone & zcol[k].any(axis=1)]] = 1
        flat, pts = flat[~alone], pts[~alone]
        full, part, leaves = leaf_open(obstacles, pts, spacing, tp)
        kind.reshape(-1)[flat[full]] = 1
        held = leaves.reshape(len(part), LEAVES ** 3).any(axis=1)
        part, leaves = part[held], leaves[held]
        pflat = flat[part]
        kind.reshape(-1)[pflat] = 2
    return kind, pflat, leaves, zcol


def positions(win, obstacles, free: np.ndarray, t: float) -> np.ndarray:
    """The robot positions of ``win`` (free voxels that pass the body test,
    :func:`verify.reach.body_fits`, and hold an open leaf), ``free.shape`` bool."""
    return _kinds(win, obstacles, free, t)[0] > 0


def slab_body(win, obstacles, free: np.ndarray, t: float, seeds=()) -> tuple[SlabBody, list[np.ndarray]]:
    """The robot positions of ``win`` (a Window or a Grid) in pieces, erosion radius ``t`` > 0
    [m], ``free`` its free voxels; and for each ``(cells (k, 3) int64 slab indices, points
    (k, 3) [m])`` of ``seeds`` the piece standing for each point (-1: its cell is no robot
    position): the cell's node, or in a partial voxel the piece of the point's leaf, else of
    the open leaf nearest it (lowest index on ties)."""
    shape = free.shape
    sx, ny, nz = shape
    kind, pflat, leaves, zcol = _kinds(win, obstacles, free, t)
    whole = kind == 1
    wlab, nw = label(whole)
    plab, npc = _label_leaves(leaves)
    del leaves
    plab[plab > 0] += nw                    # node ids: whole voxels 1..nw, leaf pieces after
    nodes = nw + npc

    def side(cells: np.ndarray, idx: tuple) -> np.ndarray:
        """Node ids (0 closed) of the leaves ``idx`` (per axis: a leaf index, or all) of the
        robot positions ``cells (P, 3)``: ``(P, L, ...)``, one axis of L per axis left."""
        c0, c1, c2 = cells.T
        out = np.zeros((len(cells),) + (LEAVES,) * sum(isinstance(i, slice) for i in idx), dtype=np.int64)
        w = kind[c0, c1, c2] == 1
        if w.any():
            # A whole voxel's open leaves: those the surface leaves open in its layer.
            val = zcol[c2[w]][:, None, None, :] * wlab[c0[w], c1[w], c2[w]].astype(np.int64)[:, None, None, None]
            out[w] = np.broadcast_to(val, (len(val), LEAVES, LEAVES, LEAVES))[(slice(None),) + idx]
        p = ~w
        if p.any():
            rows = np.searchsorted(pflat, np.ravel_multi_index((c0[p], c1[p], c2[p]), shape))
            out[p] = plab[rows][(slice(None),) + idx]
        return out

    pairs = []
    if len(pflat):
        pc = np.stack(np.unravel_index(pflat, shape), axis=1)
        for d in product((-1, 0, 1), repeat=3):
            if d == (0, 0, 0):
                continue
            v = pc + np.array(d)
            ok = np.all((v >= 0) & (v < np.array(shape)), axis=1)
            kv = np.zeros(len(v), dtype=np.int8)
            kv[ok] = kind[v[ok, 0], v[ok, 1], v[ok, 2]]
            # A partial neighbour's pair is taken once, from its forward side.
            ok &= (kv == 1) | ((kv == 2) & (d > (0, 0, 0)))
            # A whole neighbour open in every leaf meets every open leaf of the partial
            # voxel's boundary toward it: its pieces there, no shifts to try.
            deep = np.zeros(len(v), dtype=bool)
            deep[ok] = (kv[ok] == 1) & zcol[v[ok, 2]].all(axis=1)
            u, w = pc[deep], v[deep]
            for c in range(0, len(u), PAIR_CHUNK):
                vals = side(u[c:c + PAIR_CHUNK], _boundary(d, 1)).reshape(len(u[c:c + PAIR_CHUNK]), -1)
                mine = wlab[w[c:c + PAIR_CHUNK, 0], w[c:c + PAIR_CHUNK, 1], w[c:c + PAIR_CHUNK, 2]].astype(np.int64)
                row, col = np.nonzero(vals)
                if len(row):
                    key = np.unique(vals[row, col] * (nodes + 1) + mine[row])
                    pairs.append(np.stack([key // (nodes + 1), key % (nodes + 1)], axis=1))
            ok &= ~deep
            u, v = pc[ok], v[ok]
            for c in range(0, len(u), PAIR_CHUNK):
                pairs.append(_leaf_pairs(side(u[c:c + PAIR_CHUNK], _boundary(d, 1)),
                                         side(v[c:c + PAIR_CHUNK], _boundary(d, -1))))
    edges = np.concatenate(pairs) if pairs else np.zeros((0, 2), dtype=np.int64)
    if nodes:
        g = sparse.coo_matrix((np.ones(len(edges), dtype=np.int8), (edges[:, 0] - 1, edges[:, 1] - 1)),
                              shape=(nodes, nodes))
        n, comp = csgraph.connected_components(g, directed=False)
        # Pieces numbered by their first node (whole voxels in label order, then leaf pieces):
        # the same slab gives the same numbers.
        first = np.full(n, nodes, dtype=np.int64)
        np.minimum.at(first, comp, np.arange(nodes))
        rank = np.empty(n, dtype=np.int64)
        rank[np.argsort(first, kind="stable")] = np.arange(n)
        piece = rank[comp]                                             # node id - 1 -> piece
    else:
        n, piece = 0, np.zeros(0, dtype=np.int64)
    lut = np.concatenate([[-1], piece]).astype(np.int64)              # node id -> piece
    # Partial voxels: one row per distinct piece they hold.
    held = lut[plab.reshape(len(pflat), LEAVES ** 3)]                           # (q, L^3), -1 closed
    key = np.unique(np.repeat(np.arange(len(pflat), dtype=np.int64), held.shape[1]) * (n + 1)
                    + (held.reshape(-1) + 1))
    key = key[key % (n + 1) > 0]
    part_flat = pflat[key // (n + 1)]
    part_piece = key % (n + 1) - 1
    del held, key

    def face(x: int, leaf: int) -> Face:
        wv = np.where(kind[x] == 1, lut[wlab[x]] + 1, 0)
        jk = np.argwhere(kind[x] == 2).astype(np.int64)
        if len(jk):
            rows = np.searchsorted(pflat, np.ravel_multi_index((np.full(len(jk), x), jk[:, 0], jk[:, 1]), shape))
            lv = lut[plab[rows, leaf]] + 1
        else:
            lv = np.zeros((0, LEAVES, LEAVES), dtype=np.int64)
        return Face(wv.astype(np.min_scalar_type(n + 1)), jk, lv.astype(np.int64))

    # Each piece's whole voxels, so that a count of the reachable ones needs no relabelling.
    whole_counts = np.bincount(lut[1:nw + 1], weights=np.bincount(wlab.reshape(-1), minlength=nw + 1)[1:],
                               minlength=n).astype(np.int64) if nw else np.zeros(n, dtype=np.int64)
    body = SlabBody(n, np.packbits(whole, axis=2), lut[1:nw + 1].copy(), part_flat, part_piece,
                    face(0, 0), face(sx - 1, LEAVES - 1), voxels=int(np.count_nonzero(kind)),
                    whole_counts=whole_counts)
    found = []
    for cells, points in seeds:
        found.append(_seed_pieces(win, kind, wlab, plab, pflat, lut, cells, points))
    return body, found


def _seed_pieces(win, kind, wlab, plab, pflat, lut, cells: np.ndarray, points: np.ndarray) -> np.ndarray:
    """The piece standing for each point in its cell (see :func:`slab_body`), ``(k,) int64``."""
    cells = np.asarray(cells, dtype=np.int64).reshape(-1, 3)
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    out = np.full(len(cells), -1, dtype=np.int64)
    spacing = np.asarray(win.spacing, dtype=np.float64)
    step = spacing / LEAVES
    for m, (c, p) in enumerate(zip(cells, points)):
        kk = kind[c[0], c[1], c[2]]
        if kk == 1:
            out[m] = lut[wlab[c[0], c[1], c[2]]]
        elif kk == 2:
            lab = plab[np.searchsorted(pflat, np.ravel_multi_index(tuple(c), kind.shape))]
            lo = np.array([win.axis(a)[c[a]] for a in range(3)]) - 0.5 * spacing
            at = np.argwhere(lab > 0)
            dist = np.round(np.linalg.norm(lo + (at + 0.5) * step - p, axis=1), 9)
            best = at[np.lexsort((at[:, 2], at[:, 1], at[:, 0], dist))[0]]
            out[m] = lut[lab[best[0], best[1], best[2]]]
    return out


def face_joins(a: Face, base_a: int, b: Face, base_b: int, z: np.ndarray, dz: float, t: float,
               slack: float) -> np.ndarray:
    """Pairs of global piece ids joined across a slab face at the leaf level, for the pairs of
    voxels where one is partial (:func:`verify.blocks._face_joins` joins the one-node voxels
    among themselves): ``a`` the last layer of one slab, ``b`` the first of the next, ``z``
    the layers' centres [m] (the surface's leaves of one-node voxels). ``(k, 2) int64``."""
    zcol = depth_leaves(z, dz, t, slack)
    ny, nz = a.whole.shape
    ka = np.zeros((ny, nz), dtype=np.int64)
    kb = np.zeros((ny, nz), dtype=np.int64)
    ka[a.jk[:, 0], a.jk[:, 1]] = np.arange(1, len(a.jk) + 1)
    kb[b.jk[:, 0], b.jk[:, 1]] = np.arange(1, len(b.jk) + 1)

    def layer(f: Face, k: np.ndarray, j: np.ndarray, kz: np.ndarray) -> np.ndarray:
        """(P, L, L) face leaves of cells (j, kz) of face ``f`` (index map ``k``)."""
        out = np.zeros((len(j), LEAVES, LEAVES), dtype=np.int64)
        row = k[j, kz]
        p = row > 0
        out[p] = f.leaves[row[p] - 1]
        w = ~p & (f.whole[j, kz] > 0)
        out[w] = zcol[kz[w]][:, None, :] * f.whole[j[w], kz[w]].astype(np.int64)[:, None, None]
        return out

    out = []
    for dj, dk in product((-1, 0, 1), repeat=2):
        # Voxel (j, k) of a meets (j + dj, k + dk) of b; the pair counts when either is
        # partial, so only the partial voxels of either face and their neighbours are looked
        # at (a face is mostly one-node voxels or rock).
        j = np.concatenate([a.jk[:, 0], b.jk[:, 0] - dj])
        kz = np.concatenate([a.jk[:, 1], b.jk[:, 1] - dk])
        inside = (j >= max(0, -dj)) & (j < ny - max(0, dj)) & (kz >= max(0, -dk)) & (kz < nz - max(0, dk))
        j, kz = j[inside], kz[inside]
        if len(j):
            # A pair of two partial voxels is listed from both faces: once is enough.
            flat = np.unique(j * nz + kz)
            j, kz = flat // nz, flat % nz
        j2, k2 = j + dj, kz + dk
        open_a = (a.whole[j, kz] > 0) | (ka[j, kz] > 0)
        open_b = (b.whole[j2, k2] > 0) | (kb[j2, k2] > 0)
        sel = open_a & open_b
        if not sel.any():
            continue
        la = layer(a, ka, j[sel], kz[sel])
        lb = layer(b, kb, j2[sel], k2[sel])
        d = (dj, dk)
        ia = (slice(None),) + tuple(slice(None) if s == 0 else (LEAVES - 1 if s > 0 else 0) for s in d)
        ib = (slice(None),) + tuple(slice(None) if s == 0 else (0 if s > 0 else LEAVES - 1) for s in d)
        pairs = _leaf_pairs(la[ia], lb[ib])
        if len(pairs):
            out.append(np.stack([pairs[:, 0] - 1 + base_a, pairs[:, 1] - 1 + base_b], axis=1))
    if not out:
        return np.zeros((0, 2), dtype=np.int64)
    return np.unique(np.concatenate(out), axis=0)
