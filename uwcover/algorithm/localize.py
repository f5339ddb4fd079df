"""Relative positions from USBL and depth readings (eqs. 8-9), the localization chain of
Theorem 2 (a robot's position is its predecessor's plus the measured relative position), and a
cooperative least-squares estimate over every fix of the run.

Why a third estimate: eq. 8 takes the horizontal range as sqrt(|rng^2 - dz^2|). For a robot
nearly straight above or below the robot that measures it, rng and |dz| almost cancel and the
range noise is multiplied by d / h (4.4 m RMS at d = 100 m straight down against 0.2 m at
h = 100 m, with the default sigmas), and the chain passes the error on to every later hop. The
least-squares fit goes back to what the sensors measured (bearing, slant range, depth
difference; :class:`~uwcover.sim.sensors.Sensors`), weights each by its own noise, and lets the
other fixes of the network decide what a near-vertical fix cannot.
"""
from __future__ import annotations

import numpy as np

#: Sigmas below these are taken as these (a noise-free scene would weigh by 1 / 0): they only
#: set relative weights, and noise-free fixes agree exactly at any weights.
MIN_RANGE_SIGMA = 1e-6   # [m]
MIN_DEPTH_SIGMA = 1e-6   # [m]
MIN_BEARING_SIGMA = 1e-9  # [rad]
MIN_ELEVATION_SIGMA = 1e-9  # [rad]
#: Levenberg-Marquardt stops once no coordinate moves more than this [m] in a step, or once a
#: step lowers the cost (the sum of squared residuals in units of their sigmas, about one per
#: residual at the answer) by less than COST_TOLERANCE of itself: at 30,000 residuals, a
#: millionth of one sigma squared, nothing a statistic could tell apart. A noise-free fit's
#: cost falls by most of itself each step to the end, so only the step rule stops it.
STEP_TOLERANCE = 1e-7
COST_TOLERANCE = 1e-11
#: ... or once a step lowers the cost by less than CHI2_TOLERANCE (in the cost's own units,
#: sigmas squared) while that is under SETTLED of the cost, i.e. the cost is what the noise
#: leaves and no longer falls. For a quadratic cost, a point E above the minimum is within
#: sqrt(E) standard deviations of it along any direction (each robot's coordinates by their
#: own sigma), whatever the number of robots; in the last steps of a large fit E is a few times
#: the last decrease (the steps shrink by about 0.75 each), so this stops within about 0.2 sigma.
#: Without it the fit ran on for robots nearly straight below a neighbour, a few of which creep
#: along their flat valley by millimetres while every other step is refused (its bearing
#: flips): 48 factorizations at 100,000 robots, 21 with it. SETTLED keeps it from a noise-free
#: fit, whose cost falls by most of itself each step to the end.
CHI2_TOLERANCE = 1e-2
SETTLED = 1e-3


def relative_position(bearing: float, slant_range: float, depth_n: float, depth_m: float) -> np.ndarray:
    """Position of n relative to m from m's bearing [rad], the shared range [m] and both depths [m].

    eq. 8: rng_p = sqrt(|rng^2 - (d(m) - d(n))^2|); eq. 9: [rng_p cos brg, rng_p sin brg, d(n) - d(m)].
    Returns ``(3,) float`` [m].
    """
    dz = depth_n - depth_m
    horizontal = np.sqrt(abs(slant_range * slant_range - dz * dz))
    return np.array([horizontal * np.cos(bearing), horizontal * np.sin(bearing), dz])


def chain(estimate_m: np.ndarray, relative_n_wrt_m: np.ndarray) -> np.ndarray:
    """Theorem 2: n's coordinates are m's coordinates plus n's position relative to m."""
    return np.asarray(estimate_m, dtype=float) + relative_n_wrt_m


def fix_readings(rel: np.ndarray, slant: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The sensor readings behind fixes as eq. 9 reports them.

    ``rel: (k, 3)`` [m] relative positions (eq. 9), ``slant: (k,)`` [m] measured ranges (eq. 6)
    -> ``bearing (k,)`` [rad] (eq. 5, recovered as atan2 of the horizontal part), ``dz (k,)`` [m]
    (d(n) - d(m), eq. 7 twice) and ``has_bearing (k,) bool``: False where eq. 8 gave a zero
    horizontal range, which carries no bearing.
    """
    rel = np.asarray(rel, dtype=float).reshape(-1, 3)
    has_bearing = (rel[:, 0] != 0.0) | (rel[:, 1] != 0.0)
    return np.arctan2(rel[:, 1], rel[:, 0]), rel[:, 2].copy(), has_bearing


def anchored(n: int, anchors: np.ndarray, observer: np.ndarray, target: np.ndarray) -> np.ndarray:
    """Which of ``n`` robots a chain of fixes ties to an anchor: ``(n,) bool``.

    ``anchors: (a,)`` robot indices; ``observer, target: (k,)`` the two robots of each fix."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    ok = np.zeros(n, dtype=bool)
    if n == 0:
        return ok
    adj = coo_matrix((np.ones(len(observer)), (np.asarray(observer), np.asarray(target))), shape=(n, n))
    _, label = connected_components(adj, directed=False)
    ok[np.isin(label, label[np.asarray(anchors, dtype=np.int64)])] = True
    return ok


def cooperative(init: np.ndarray, anchors: np.ndarray, anchor_pos: np.ndarray,
                observer: np.ndarray, target: np.ndarray, rel: np.ndarray, slant: np.ndarray, *,
                bearing_sigma: float, range_sigma: float, depth_sigma: float,
                elevation: np.ndarray | None = None,
                elevation_sigma: float = 0.0, max_iterations: int = 200) -> np.ndarray:
    """Least-squares positions of every robot from every USBL fix, anchored at the ships' GPS.

    ``init: (n, 3)`` [m] starting positions (the chain's estimates; NaN where none);
    ``anchors: (a,)`` robot indices held at ``anchor_pos: (a, 3)`` [m] (first robots at their
    ship); fix k: robot ``observer[k]`` measured robot ``target[k]`` (``(k,)`` int) as
    ``rel[k]`` (eq. 9, ``(k, 3)`` [m]) with slant range ``slant[k]`` [m].
    Sigmas: ``bearing_sigma`` [rad], ``range_sigma`` [m], ``depth_sigma`` [m] per depth reading.
    ``elevation: (k,)`` [rad] each fix's elevation angle atan2(z_n - z_m, horizontal distance)
    from a USBL that reports it (``elevation_sigma`` [rad]), NaN where it did not.

    Each fix is modelled as what the sensors draw, each reading with its own variance: the
    slant range |x_n - x_m| (sigma_r), the depth difference z_n - z_m (two depth readings,
    sqrt(2) sigma_d) and the bearing atan2 of the horizontal part (sigma_b, wrapped). So a
    near-vertical fix constrains mostly z and the direction, and the horizontal distance comes
    from the fixes that can tell it (a bearing from the side, ranges at other angles); eq. 8's
    |rng^2 - dz^2|, which folds a negative difference into a positive distance, is never used.
    What the fixes do not hold no weighting recovers: a robot straight below its only
    neighbour knows h^2 = 2 d (rng - dz) only to 2 d sigma (24 m^2 at d = 100 m for one fix
    of the default sigmas, 14 m^2 for the three fixes such a pair has), so its horizontal
    distance from the neighbour stays uncertain by metres. An elevation reading (a USBL's
    array gives it with the bearing; the paper's model has none) pins it: straight below,
    the horizontal distance is d cos(elevation), known to d sigma_e (0.17 m at d = 100 m and
    0.1 deg), one more residual per fix, atan2(dz, h) in units of ``elevation_sigma``.
    Solved by Levenberg-Marquardt on the sparse Jacobian (:func:`levenberg_marquardt`) from
    ``init``.

    Returns ``(n, 3)`` [m]: anchors at ``anchor_pos``, robots no chain of fixes ties to an
    anchor NaN. Noise-free fixes give the true positions to rounding.
    """
    from scipy.sparse import csr_matrix

    init = np.asarray(init, dtype=float).reshape(-1, 3)
    n = len(init)
    anchors = np.asarray(anchors, dtype=np.int64).reshape(-1)
    observer = np.asarray(observer, dtype=np.int64).reshape(-1)
    target = np.asarray(target, dtype=np.int64).reshape(-1)
    out = np.full((n, 3), np.nan)
    out[anchors] = np.asarray(anchor_pos, dtype=float).reshape(-1, 3)
    ok = anchored(n, anchors, observer, target)
    free = ok.copy()
    free[anchors] = False
    # Fixes between two anchors tell nothing about the unknowns.
    use = ok[observer] & ok[target] & (free[observer] | free[target])
    observer, target = observer[use], target[use]
    bearing, dz, has_bearing = fix_readings(np.asarray(rel, dtype=float).reshape(-1, 3)[use],
                                            np.asarray(slant, dtype=float)[use])
    slant = np.asarray(slant, dtype=float)[use]
    elev = np.full(len(use), np.nan) if elevation is None else np.asarray(elevation, dtype=float).reshape(-1)
    elev = elev[use]
    ke = np.flatnonzero(np.isfinite(elev))
    elev = elev[ke]
    unknown = np.flatnonzero(free)
    if len(unknown) == 0:
        return out
    col = np.full(n, -1, dtype=np.int64)
    col[unknown] = np.arange(len(unknown))
    start = init[unknown].copy()
    # A robot with no starting point (none in the engine, which has the chain's) starts at the
    # first anchor: a start, not an answer.
    missing = ~np.isfinite(start).all(axis=1)
    if missing.any():
        start[missing] = out[anchors[0]]
    w_r = 1.0 / max(float(range_sigma), MIN_RANGE_SIGMA)
    w_z = 1.0 / (np.sqrt(2.0) * max(float(depth_sigma), MIN_DEPTH_SIGMA))
    w_b = 1.0 / max(float(bearing_sigma), MIN_BEARING_SIGMA)
    w_e = 1.0 / max(float(elevation_sigma), MIN_ELEVATION_SIGMA)
    k = len(observer)
    kb = np.flatnonzero(has_bearing)
    fixed = out.copy()

    def positions(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        p = fixed.copy()
        p[unknown] = x.reshape(-1, 3)
        return p[target], p[observer]

    def residuals(x: np.ndarray) -> np.ndarray:
        pn, pm = positions(x)
        d = pn - pm
        res_r = (np.linalg.norm(d, axis=1) - slant) * w_r
        res_z = (d[:, 2] - dz) * w_z
        res_b = (np.remainder(np.arctan2(d[kb, 1], d[kb, 0]) - bearing[kb] + np.pi, 2 * np.pi) - np.pi) * w_b
        de = d[ke]
        res_e = (np.arctan2(de[:, 2], np.hypot(de[:, 0], de[:, 1])) - elev) * w_e
        return np.concatenate([res_r, res_z, res_b, res_e])

    # Row layout: k range rows, k depth rows, len(kb) bearing rows, len(ke) elevation rows;
    # each row touches the three coordinates of the target (+) and of the observer (-) when
    # they are unknowns.
    rows_r, rows_z, rows_b = np.arange(k), k + np.arange(k), 2 * k + np.arange(len(kb))
    rows_e = 2 * k + len(kb) + np.arange(len(ke))
    n_rows = 2 * k + len(kb) + len(ke)

    # The Jacobian's pattern is every step's: where each entry goes in its CSR form is found
    # once (_csr_layout), and each step only fills the values in.
    layout: list = []

    def jacobian(x: np.ndarray) -> csr_matrix:
        pn, pm = positions(x)
        d = pn - pm
        dist = np.linalg.norm(d, axis=1)
        g_r = np.where(dist[:, None] > 0, d / np.where(dist > 0, dist, 1.0)[:, None], 0.0) * w_r
        g_z = np.tile([0.0, 0.0, w_z], (k, 1))
        db = d[kb]
        h2 = db[:, 0] ** 2 + db[:, 1] ** 2
        inv = np.where(h2 > 0, 1.0 / np.where(h2 > 0, h2, 1.0), 0.0) * w_b
        g_b = np.stack([-db[:, 1] * inv, db[:, 0] * inv, np.zeros(len(kb))], axis=1)
        # d atan2(z, h) = (h dz - z dh) / r^2, dh = (x dx + y dy) / h; nothing at h = 0
        de = d[ke]
        h = np.hypot(de[:, 0], de[:, 1])
        r2 = h * h + de[:, 2] ** 2
        inv_r2 = np.where(r2 > 0, 1.0 / np.where(r2 > 0, r2, 1.0), 0.0) * w_e
        zh = np.where(h > 0, de[:, 2] / np.where(h > 0, h, 1.0), 0.0)
        g_e = np.stack([-zh * de[:, 0] * inv_r2, -zh * de[:, 1] * inv_r2, h * inv_r2], axis=1)
        data, ri, ci = [], [], []
        for rows, g, fix in ((rows_r, g_r, slice(None)), (rows_z, g_z, slice(None)), (rows_b, g_b, kb),
                             (rows_e, g_e, ke)):
            for who, sign in ((target[fix], 1.0), (observer[fix], -1.0)):
                c = col[who]
                has = c >= 0
                for axis in range(3):
                    data.append(sign * g[has, axis])
                    if not layout:
                        ri.append(rows[has])
                        ci.append(3 * c[has] + axis)
        shape = (n_rows, 3 * len(unknown))
        if not layout:
            layout.append(_csr_layout(np.concatenate(ri), np.concatenate(ci), n_rows))
        if layout[0] is None:  # an entry twice (never in a fit: a fix between two robots)
            return csr_matrix((np.concatenate(data), (np.concatenate(ri), np.concatenate(ci))), shape=shape)
        indices, indptr, take = layout[0]
        jac = csr_matrix((np.concatenate(data)[take], indices, indptr), shape=shape)
        jac.has_canonical_format = True  # what the COO route's sum_duplicates leaves, and true
        return jac

    out[unknown] = levenberg_marquardt(residuals, jacobian, start.reshape(-1), max_iterations).reshape(-1, 3)
    return out


def _csr_layout(rows: np.ndarray, cols: np.ndarray, n_rows: int
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """Where the entries ``(rows[e], cols[e])`` (``(m,)`` int each) of a sparse matrix with
    ``n_rows`` rows go in its canonical CSR form: ``(indices (m,), indptr (n_rows + 1,), take
    (m,))`` with ``data[take]`` its values in that order, the order ``csr_matrix((data, (rows,
    cols)))`` puts them in (row by row, columns ascending); ``None`` when an entry comes twice
    (that constructor would sum them)."""
    take = np.lexsort((cols, rows))
    r, c = rows[take], cols[take]
    if len(take) > 1 and np.any((r[1:] == r[:-1]) & (c[1:] == c[:-1])):
        return None
    index = np.int32 if max(len(take), int(c.max(initial=0)) + 1) < 2 ** 31 else np.int64
    indptr = np.searchsorted(r, np.arange(n_rows + 1)).astype(index)
    return c.astype(index), indptr, take


def levenberg_marquardt(residuals, jacobian, x: np.ndarray, max_iterations: int) -> np.ndarray:
    """Minimise |residuals(x)|^2 from ``x: (p,)`` with a sparse ``jacobian(x): (q, p)``.

    Each step solves the damped normal equations (J^T J + lambda diag(J^T J)) dx = -J^T r
    with a sparse direct solver (:func:`solve_normal`): a few tens of milliseconds for
    thousands of robots, where
    an iterative solver (lsmr in ``scipy.optimize.least_squares``) needed minutes at 2,000 robots
    to reach the tight tolerance a noise-free fit must meet. A step is taken only if it lowers
    the cost; the loop ends when a step moves no coordinate by more than
    :data:`STEP_TOLERANCE` (or 1e-12 of the largest coordinate), or lowers the cost by less than
    :data:`COST_TOLERANCE` of itself, or by less than :data:`CHI2_TOLERANCE` once the cost has
    settled (:data:`SETTLED`). Near the answer the steps of a well-posed fit shrink quadratically,
    so the last one leaves far less than that; a robot the fixes barely pin (straight below a
    lone neighbour) slides along a flat valley, and running that to 1e-12 took 80 steps at
    8,490 robots where the cost stopped moving after 31. Deterministic: same input, same bits.
    """
    from scipy.sparse import diags

    r = residuals(x)
    cost = float(r @ r)
    lam = 1e-3
    solve = NormalSolver()  # every step's system has one pattern: its ordering, computed once
    for _ in range(max_iterations):
        if cost == 0.0:
            break
        jac = jacobian(x)
        g = jac.T @ r
        normal = (jac.T @ jac).tocsc()
        d = normal.diagonal()
        d = np.maximum(d, 1e-12 * max(float(d.max()), 1.0))  # a coordinate no row touches
        while True:
            step = solve((normal + diags(lam * d)).tocsc(), -g)
            r_new = residuals(x + step)
            cost_new = float(r_new @ r_new)
            if np.isfinite(cost_new) and cost_new <= cost:
                break
            lam *= 10.0
            if lam > 1e12:  # no step lowers the cost: a minimum to rounding
                return x
        lowered = cost - cost_new
        x, r, cost = x + step, r_new, cost_new
        lam = max(lam / 10.0, 1e-12)
        if (lowered < COST_TOLERANCE * cost or (lowered < CHI2_TOLERANCE and lowered < SETTLED * cost)
                or np.max(np.abs(step)) <= max(STEP_TOLERANCE, 1e-12 * float(np.max(np.abs(x))))):
            break
    return x



def solve_normal(a, b: np.ndarray) -> np.ndarray:
    """x with ``a x = b`` for a symmetric positive definite ``a: (p, p)`` (sparse CSC) and
    ``b: (p,)``: SuperLU with the minimum-degree ordering of A^T + A and no pivoting (the
    diagonal of a positive definite matrix needs none). COLAMD, SuperLU's default, orders
    for an unsymmetric matrix: on these systems its factors hold 2.4 times the entries
    (8.2 M against 3.4 M at 25,000 robots, bench/scale.py's site)."""
    from scipy.sparse.linalg import splu

    lu = splu(a, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0, options={"SymmetricMode": True})
    return lu.solve(b)


class NormalSolver:
    """:func:`solve_normal`, bit for bit, with the ordering computed once per sparsity pattern.

    The damped normal equations of every Levenberg-Marquardt step share one pattern (the
    Jacobian's), and the minimum-degree ordering SuperLU computes for it took about half of
    each factorization (0.09 s of which 0.05 s at 10,000 robots). The first matrix of a
    pattern is factorized as :func:`solve_normal` does and its column permutation kept
    (SuperLU's ``perm_c``, the ordering after its elimination-tree postorder). A later one is
    permuted by it symmetrically, each column's entries left in the order SuperLU saw them
    (the canonical, sorted one of the unpermuted matrix: the order of a column's entries sets
    the order of the sums in the factorization, hence its last bits), and factorized in its
    natural order; the answer is permuted back. Same factors, same solve: the same bits as
    :func:`solve_normal` (tests/test_localize_ordering.py).
    """

    def __init__(self) -> None:
        self._pattern: tuple[np.ndarray, np.ndarray] | None = None  # (indptr, indices) ordered for
        self._perm: np.ndarray | None = None   # perm_c: column i of a goes to position perm[i]
        self._inv: np.ndarray | None = None    # its inverse: position j holds column inv[j]
        self._take: np.ndarray | None = None   # for each entry of the permuted matrix, a's entry
        self._indices: np.ndarray | None = None
        self._indptr: np.ndarray | None = None

    def __call__(self, a, b: np.ndarray) -> np.ndarray:
        """x with ``a x = b``: ``a: (p, p)`` sparse CSC symmetric positive definite, ``b: (p,)``."""
        from scipy.sparse import csc_matrix
        from scipy.sparse.linalg import splu

        a = csc_matrix(a)
        a.sum_duplicates()  # canonical (sorted, summed), as splu makes it
        if self._pattern is None or not (np.array_equal(a.indptr, self._pattern[0])
                                         and np.array_equal(a.indices, self._pattern[1])):
            lu = splu(a, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0, options={"SymmetricMode": True})
            self._remember(a, np.asarray(lu.perm_c))
            return lu.solve(b)
        p = csc_matrix((a.data[self._take], self._indices, self._indptr), shape=a.shape)
        # Its columns keep a's order of entries, which is not sorted in the new numbering:
        # told canonical, splu takes them as they are instead of sorting them.
        p.has_canonical_format = True
        lu = splu(p, permc_spec="NATURAL", diag_pivot_thresh=0.0, options={"SymmetricMode": True})
        x = np.empty_like(np.asarray(b, dtype=float))
        x[self._inv] = lu.solve(np.asarray(b, dtype=float)[self._inv])
        return x

    def _remember(self, a, perm: np.ndarray) -> None:
        """Keep the pattern of ``a`` (CSC, canonical) and what permuting it by ``perm`` takes:
        column j of the permuted matrix is column inv[j] of a, rows renumbered by perm."""
        inv = np.empty_like(perm)
        inv[perm] = np.arange(len(perm))
        lengths = np.diff(a.indptr)[inv]
        indptr = np.concatenate([[0], np.cumsum(lengths)])
        # Entry e of new column j is entry e - indptr[j] of old column inv[j].
        take = np.arange(indptr[-1]) + np.repeat(a.indptr[:-1][inv] - indptr[:-1], lengths)
        self._pattern = (a.indptr.copy(), a.indices.copy())
        self._perm, self._inv, self._take = perm, inv, take
        self._indices = perm[a.indices[take]].astype(a.indices.dtype)
        self._indptr = indptr.astype(a.indptr.dtype)
