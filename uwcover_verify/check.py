"""``check``: run every check of a deployment against its scene and return the :class:`Verdict`.

What fails the verdict (``enforced``), and why:

- ``coverage``, ``los_coverage``: a *reachable* hole component larger than ``hole_tolerance``
  [m^3] (default 0: any hole). Holes in pockets no ship's robot can reach are reported, not
  failed: Algorithm 1 cannot close them. Unobservable water (reachable water that no
  reachable robot position sees within the fleet's largest r_dc along a clear segment,
  :func:`verify.sight.unobservable_cells`, shown by an exhaustive search) is set apart from
  the holes before they are judged: reported (``Verdict.unobservable``, the JSON's
  ``unobservable``), never failed.
- ``reachability``: a placed robot is no reachable robot position (free space eroded by the
  scene's ``sensing.body_radius``, flooded from the drop points: :mod:`verify.reach`), or a
  ship's drop point has no free voxel (then nothing would count as reachable and every hole
  would be excused, so this must fail).
- ``downlink``: a placed robot no first robot (``index == 1``) reaches by directed links
  (Theorems 1 and 3 promise it).
- ``uplink``: a robot with no directed route back to a first robot. Reported always; enforced
  only with ``require_uplink``. Algorithm 1 line 16 sends the arrival report over such a route,
  but no theorem promises one: with the paper's heterogeneous ranges a 50 m robot placed 70 m
  from a 100 m host hears it and cannot answer, and the engine models the lost report with a
  timeout. Failing on it by default would fail every faithful run on a property the paper
  never claims; it is a real finding, so the figures and the summary always show it.
- ``symmetric``: robots not joined to a first robot by two-way links. Reported, never enforced.
- ``localization``: largest |estimate - position| above ``max_loc_error`` [m], default 10 m.
  The paper's eq. 8 takes the horizontal range as sqrt(rng^2 - (d(m) - d(n))^2): for a robot
  almost straight above or below its host the range noise is amplified to about
  sqrt(2 d sigma) (4.5 m at d = 100 m, sigma = 0.1 m), and later hops inherit it. Honest runs
  of the paper scene show up to 6.9 m for the chain (seeds 0 to 19, ``bench/localization.py``);
  10 m clears them, and a robot
  localized 20 m off is still caught. ``not_applicable`` without estimates. The figures and
  the summary also give each method in the robots' ``estimates`` (literal, chain,
  cooperative), per hop count; only ``estimate`` is enforced (:mod:`verify.localization`).
- ``safe_paths``: a travelled segment crossing an obstacle or leaving the workspace, or a final
  position in a solid or outside.
- ``consistency``: the record agrees with itself, the scene and the geometry
  (:mod:`verify.consistency`): every recorded edge is a link of the verifier's own rule
  (within the source's r_dc on a clear segment) between two placed robots, its weight, the
  measured range, within max(1 m, 6 sigma) of the distance, and a run's record with no
  edges where the geometry gives links fails; each ship's robots listed are at most those it
  carries and those out of it are its ``dropped``; drop indexes are unique per ship; every
  path starts at its ship's drop point; the ships are the scene's (same count, same
  positions); ``t_drop <= t_arrive``; every ``host`` and ``replaces`` names a robot of the
  record; every ``ship`` names a ship of the scene. A deployment without ships, edges or
  drop order (a CSV) has nothing to contradict.
- ``certified`` (with ``certify_eps``): the octree certificate leaves a hole or an undecided
  cell (see :mod:`verify.certified`).

Roots of the network: placed robots with ``index == 1`` (each ship's first robot) that sit at
their ship's drop point, within the placement tolerance (3 placement sigma of the scene, at
least 1 mm): a first robot elsewhere is no root (and ``consistency`` names it), so setting
``index`` cannot make a stray robot one. A deployment without drop order (a CSV) has none;
then the roots are the placed robots within their own r_dc of a scene ship, on a safe
segment: robots the ship can talk to directly.
"""
from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np

from uwcover_verify.blocks import DEFAULT_BLOCK_VOXELS, Scan, scan
from uwcover_verify.consistency import at_drop_point as _at_drop_point
from uwcover_verify.consistency import consistency_check
from uwcover_verify.energy import energy_check
from uwcover_verify.geometry import Obstacles
from uwcover_verify.grid import make_grid
from uwcover_verify.holes import split
from uwcover_verify.links import find_links, hops_from, link_budget_check, record_pairs
from uwcover_verify.localization import fixes_beyond_range, localization_check
from uwcover_verify.paths import path_failures
from uwcover_verify.sight import unobservable_cells, unobservable_points
from uwcover_verify.verdict import MAX_WHERE, CheckResult, Verdict

if TYPE_CHECKING:  # for the annotations only
    from uwcover.deployment import Deployment, RobotRecord
    from uwcover.scene import Scene, Workspace
    from uwcover_verify.holes import HoleSet
    from uwcover_verify.paths import PathFailure

Progress = Callable[[str, float], None]


def check(deployment: Deployment, scene: Scene, *, resolution: float = 1.0, los: bool = True,
          certify_eps: float | None = None, hole_tolerance: float = 0.0,
          max_loc_error: float = 10.0, progress: Progress | None = None,
          require_uplink: bool = False, block_voxels: int = DEFAULT_BLOCK_VOXELS,
          cull: bool = True, body_radius: float | None = None, coarse: bool = False,
          client: Any = None, workers: int | None = None, observed: dict[Any, Any] | None = None) -> Verdict:
    """Verify ``deployment`` (a ``uwcover.deployment.Deployment``) in ``scene`` (a
    ``uwcover.scene.Scene``).

    ``resolution`` [m]: voxel edge (at most; cells tile the workspace exactly).
    ``los``: run the line-of-sight check. ``certify_eps`` [m]: also run the certified octree
    check with that finest cell edge. ``hole_tolerance`` [m^3], ``max_loc_error`` [m]: see the
    module docstring. ``progress(stage, fraction)`` is called during long work.
    ``block_voxels``: the voxel checks run in slabs of at most this many voxels (whole x
    layers, at least one), which bounds memory; the verdict is the same for any value
    (:mod:`verify.blocks`). ``cull``: cast only the line-of-sight rays that could be blocked;
    the verdict is the same either way (:mod:`verify.sight`). ``body_radius`` [m]: the
    robot's size for the reachable positions (:mod:`verify.reach`), default the scene's
    ``sensing.body_radius``.
    ``coarse``: accept voxels coarser than a quarter of the smallest placed r_dc (an
    inconclusive verdict); else they are refused, as ``verify`` refuses them
    (:mod:`verify.resolution`).
    ``client``: a ``distributed.Client``; ``workers``: else a local cluster of that many
    single-threaded worker processes, started and closed here (0 or ``None``: this process).
    The slabs then run as the cluster's tasks, the joins here: the same verdict
    (:mod:`verify.distributed`).
    ``observed``: a dict the caller keeps over the checks of one run (the pipeline's repair
    keeps one): voxels whose observability was decided are not asked again while the
    reachable positions and the range stay the same (they do not depend on the robots). The
    unobservable water is the same; the ``unobservable`` figures count what this check asked.
    Raises ``ValueError`` on a bad parameter (``CoarseResolution``, a ``ValueError``, for
    coarse voxels).
    """
    from uwcover_verify.resolution import check_resolution, placed_radii

    check_resolution(scene, placed_radii(deployment), resolution, coarse=coarse,
                     certify=certify_eps is not None, flag="resolution", escape="coarse=True")
    if not hole_tolerance >= 0:
        raise ValueError(f"hole_tolerance must be >= 0 m^3, got {hole_tolerance!r}")
    if not max_loc_error >= 0:
        raise ValueError(f"max_loc_error must be >= 0 m, got {max_loc_error!r}")
    if not (isinstance(block_voxels, (int, np.integer)) and block_voxels >= 1):
        raise ValueError(f"block_voxels must be a whole number >= 1, got {block_voxels!r}")
    if workers is not None and not (isinstance(workers, (int, np.integer)) and workers >= 0):
        raise ValueError(f"workers must be a whole number >= 0, got {workers!r}")
    if client is None and workers:
        from uwcover_verify.distributed import cluster

        with cluster(int(workers)) as local:
            return check(deployment, scene, resolution=resolution, los=los, certify_eps=certify_eps,
                         hole_tolerance=hole_tolerance, max_loc_error=max_loc_error,
                         progress=progress, require_uplink=require_uplink,
                         block_voxels=block_voxels, cull=cull, body_radius=body_radius,
                         coarse=coarse, client=local)
    if body_radius is None:
        body_radius = float(getattr(getattr(scene, "sensing", None), "body_radius", 0.0))
    if not body_radius >= 0:
        raise ValueError(f"body_radius must be >= 0 m, got {body_radius!r}")
    say = progress or (lambda stage, fraction: None)
    timings: dict[str, float] = {}
    clock = [time.perf_counter()]

    def lap(name: str) -> None:
        now = time.perf_counter()
        timings[name] = now - clock[0]
        clock[0] = now

    ws = scene.workspace
    grid = make_grid(ws.min, ws.max, resolution)
    placed = deployment.placed()
    ids = np.array([r.id for r in placed], dtype=np.int64)
    positions = np.array([r.position for r in placed], dtype=float).reshape(-1, 3)
    # Coverage, line of sight and the certificate judge each robot's r_d; links, roots and
    # fixes its r_c. A record of one range (the paper's eq. 1) has r_dc for both.
    radii = np.array([r.sensing_range for r in placed], dtype=float)
    link_r = np.array([r.link_range for r in placed], dtype=float)
    separate = any(r.r_d is not None or r.r_c is not None for r in placed)
    acoustics = getattr(scene, "acoustics", None)

    obstacles = Obstacles.from_scene(scene)
    ships = np.array([s.position for s in scene.ships], dtype=float).reshape(-1, 3)
    found = scan(grid, obstacles, positions, radii, ships, los=los, block_voxels=block_voxels,
                 cull=cull, body_radius=body_radius, progress=say, client=client)
    timings.update(found.timings)
    clock[0] = time.perf_counter()

    # Unobservable water: hole voxels of reachable water that are no robot position and that
    # no reachable position sees within the fleet's largest range (verify.sight). Set apart
    # from the holes: reported, never failed.
    say("observability", 0.0)
    r_max = max((float(r.sensing_range) for r in deployment.robots if r.r_dc is not None),
                default=0.0)
    holes, los_holes = found.holes, found.los_holes
    unseen = [hs for hs in (holes, los_holes) if hs is not None]
    observe = _observability(found, unseen, r_max, obstacles, observed)
    apart = observe.pop("apart")
    if apart is not None:
        holes, unobs = split(holes, apart(holes))
        if los_holes is not None:
            los_holes, unobs = split(los_holes, apart(los_holes))
    else:
        unobs = split(holes, np.zeros(len(holes.cells), dtype=bool))[1]
    lap("observability_s")

    checks: dict[str, CheckResult] = {}
    vv = grid.voxel_volume
    checks["coverage"] = _hole_check("coverage", "geometric coverage (Theorem 4)", holes,
                                     found.free_voxels, vv, hole_tolerance,
                                     apart=0 if apart is None else int(apart(found.holes).sum()))
    if los:
        # scan() sets los_holes, sight, refined_cells and refined_witness when los is true: a
        # link between an argument and fields of Scan that Scan's type does not state.
        result = _hole_check("los_coverage", "line-of-sight coverage", los_holes,  # type: ignore[arg-type]
                             found.free_voxels, vv, hole_tolerance,
                             apart=0 if apart is None else int(apart(found.los_holes).sum()))
        result.figures["rays_cast"] = found.sight.rays  # type: ignore[union-attr]
        result.figures["robots_without_rays"] = found.sight.robots_without_rays  # type: ignore[union-attr]
        result.figures["los_only_hole_volume_m3"] = float(found.los_only_voxels * vv)
        # Refinement (verify.refine): seen voxels near a surface checked at half the voxel.
        result.figures["refined_voxels_checked"] = int(found.refined_checked)
        result.figures["refined_voxels_unseen"] = int(len(found.refined_cells))  # type: ignore[arg-type]
        checks["los_coverage"] = result
    else:
        checks["los_coverage"] = CheckResult("los_coverage", "not_applicable",
                                             note="not run (los=False)")

    checks["reachability"] = _reach_check(found, scene, ids, positions, vv, body_radius)

    say("connectivity", 0.0)
    links = find_links(positions, link_r, obstacles, acoustics)
    tol = drop_tolerance(scene)
    roots, rule = _roots(placed, positions, link_r, ships, obstacles, tol)
    down = hops_from(len(ids), links.edges, roots)
    up = hops_from(len(ids), links.edges, roots, reverse=True)
    sym_edges = links.symmetric()
    sym = hops_from(len(ids), sym_edges, roots)
    net = {"robots": int(len(ids)), "roots": [int(ids[k]) for k in roots], "root_rule": rule,
           "links": int(len(links.edges)), "two_way_pairs": int(len(sym_edges) // 2),
           "one_way_links": int(len(links.edges) - len(sym_edges)),
           "blocked_pairs": int(len(links.blocked))}
    if acoustics is not None:
        net["faint_pairs"] = int(len(links.faint))
    checks["downlink"] = _reach_robots("downlink", "reached from a first robot", down, ids,
                                       positions, net, enforced=True)
    checks["uplink"] = _reach_robots("uplink", "with a route back to a first robot", up, ids,
                                     positions, net, enforced=require_uplink)
    one_way = links.one_way()
    checks["symmetric"] = _reach_robots("symmetric", "joined to a first robot by two-way links",
                                        sym, ids, positions, net, enforced=False)
    checks["symmetric"].figures["one_way"] = [
        {"from": int(ids[a]), "to": int(ids[b]),
         "distance_m": float(np.linalg.norm(positions[a] - positions[b]))}
        for a, b in one_way[:MAX_WHERE]]
    lap("connectivity_s")

    checks["consistency"] = consistency_check(deployment, scene, obstacles, tol, links)
    checks["localization"] = localization_check(placed, ids, down, max_loc_error)
    if separate:
        checks["localization"].figures["fixes_beyond_range"] = fixes_beyond_range(
            placed, positions, link_r)
    if acoustics is not None:
        pairs, _ = record_pairs(deployment.edges, ids)
        checks["link_budget"] = link_budget_check(
            acoustics, pairs if deployment.edges else links.edges, ids, positions,
            "record" if deployment.edges else "verifier")
    energy = energy_check(deployment.robots, scene)
    if energy.status != "not_applicable":
        checks["energy"] = energy
    failures = _safe_paths(deployment, obstacles, ws)
    checks["safe_paths"] = failures[0]
    lap("paths_s")

    if certify_eps is not None:
        from uwcover_verify.certified import certified_check

        say("certified", 0.0)
        checks["certified"] = certified_check(positions, radii, ws.min, ws.max, certify_eps,
                                              obstacles, has_obstacles=len(scene.obstacles) > 0)
        lap("certified_s")
    say("done", 1.0)

    inputs: dict[str, Any]
    inputs = {"scene": scene.name, "scene_sha256": scene.sha256,
              "deployment_scene_sha256": deployment.scene_sha256,
              "workspace_min": list(ws.min), "workspace_max": list(ws.max),
              "robots_total": len(deployment.robots), "robots_placed": int(len(ids)),
              "resolution_m": float(resolution), "grid_shape": list(grid.shape),
              "voxel_size_m": [float(s) for s in grid.spacing], "voxel_volume_m3": vv,
              "connectivity": 26, "los": bool(los), "hole_tolerance_m3": float(hole_tolerance),
              "max_loc_error_m": float(max_loc_error), "require_uplink": bool(require_uplink),
              "certify_eps_m": None if certify_eps is None else float(certify_eps)}
    inputs["body_radius_m"] = float(body_radius)
    if separate:
        inputs["ranges"] = "separate"
    if acoustics is not None:
        inputs["acoustics"] = dataclasses.asdict(acoustics)
    unobservable = dict(observe, body_radius_m=float(body_radius), erosion_m=float(found.erosion_m),
                        voxels=int(len(unobs.cells)), volume_m3=float(len(unobs.cells) * vv),
                        components=len(unobs.holes))
    return Verdict(checks=checks, inputs=inputs, grid=grid, holes=holes, los_holes=los_holes,
                   links=links, robot_ids=ids, positions=positions, path_failures=failures[1],
                   timings=timings, blocks=len(found.slabs), unobservable=unobs,
                   observability=unobservable, reach=found.reach,
                   # set when los is true (see the line-of-sight figures above)
                   los_witness=(found.refined_cells, found.refined_witness) if los else None)  # type: ignore[arg-type]


def _observability(found: Scan, unseen: list[HoleSet], r_max: float, obstacles: Obstacles,
                   memo: dict[Any, Any] | None = None) -> dict[str, Any]:
    """The search for unobservable water (:func:`verify.sight.unobservable_cells`) over the
    hole voxels of ``unseen`` (hole sets) that lie in reachable water and are no reachable
    robot position. Returns the figures and ``apart``: ``None`` when nothing is unobservable,
    else a function giving, for a hole set, which of its voxels are."""
    figures = {"range_m": float(r_max), "candidate_voxels": 0, "not_shown_voxels": 0, "rays_cast": 0}
    if found.erosion_m <= 0 or not unseen:
        # Every voxel of reachable water is then a reachable position: a robot there sees it.
        return dict(figures, apart=None)
    cand = []
    for hs in unseen:
        reach = np.array([h.reachable for h in hs.holes], dtype=bool)
        if len(hs.cells):
            cand.append(hs.cells[reach[hs.component]])
    cells = np.unique(np.concatenate(cand), axis=0) if cand else np.zeros((0, 3), dtype=np.int64)
    nx, ny, nz = found.grid.shape

    def code(c: np.ndarray) -> np.ndarray:
        c = np.asarray(c, dtype=np.int64).reshape(-1, 3)
        return (c[:, 0] * ny + c[:, 1]) * nz + c[:, 2]

    # A refined hole voxel (its centre seen, water inside it or beside it not, verify.refine)
    # is set apart when every point that failed it is shown unobservable; its centre is not
    # asked. Any other voxel is asked by its centre, unless it is a reachable position (a
    # robot there sees it).
    refined = found.refined_cells if found.refined_cells is not None else np.zeros((0, 3), dtype=np.int64)
    in_holes = np.isin(code(refined), code(cells))
    if len(refined):
        cells = cells[~np.isin(code(cells), code(refined))]
    if len(cells):
        # scan() maps the robot positions whenever it erodes (erosion_m > 0, checked above)
        cells = cells[~found.reach.contains(cells)]  # type: ignore[union-attr]
    figures["candidate_voxels"] = int(len(cells))
    shown = np.zeros((0, 3), dtype=np.int64)
    if len(cells):
        result = unobservable_cells(found.reach, cells, r_max, obstacles, memo=memo)
        figures["not_shown_voxels"], figures["rays_cast"] = int(result.not_shown), int(result.rays)
        if result.proof_queries:      # only where the search left cells to the box pairs' proof
            figures["proof_queries"] = int(result.proof_queries)
        shown = cells[result.unobservable].astype(np.int64)
    asked = np.flatnonzero(in_holes & found.refined_complete) if in_holes.any() else np.zeros(0, dtype=np.int64)  # type: ignore[operator]  # refined_complete is set with refined_cells
    if len(asked):
        shown = np.concatenate([shown, _refined_apart(found, asked, r_max, obstacles, figures, memo)])
    if not len(shown):
        return dict(figures, apart=None)
    keys = np.sort(code(shown))

    def apart(hs: HoleSet) -> np.ndarray:
        k = code(hs.cells)
        at = np.clip(np.searchsorted(keys, k), 0, len(keys) - 1)
        return keys[at] == k  # type: ignore[no-any-return]  # numpy types == of two arrays as Any

    return dict(figures, apart=apart)


def _refined_apart(found: Scan, asked: np.ndarray, r_max: float, obstacles: Obstacles,
                   figures: dict[str, Any], memo: dict[Any, Any] | None = None) -> np.ndarray:
    """The refined cells ``asked`` (indices of ``found.refined_cells``) whose failing points
    no reachable position sees within ``r_max`` (:func:`verify.sight.unobservable_points`),
    ``(k, 3) int64``; the figures of the search added to ``figures``. ``memo``: as
    :func:`verify.sight.unobservable_cells`', the points decided kept by their place."""
    cells, reach = found.refined_cells, found.reach
    assert cells is not None and found.refined_points is not None and found.refined_point_cell is not None
    assert reach is not None                     # scan() maps the positions when it erodes
    grid, n = found.grid, len(cells)
    mine = np.isin(found.refined_point_cell, asked)
    owner = found.refined_point_cell[mine]
    # A point shared by several cells (a rock voxel's water fails its seen neighbours) is
    # asked once; ``back`` gives each listed point's row of ``uniq``.
    uniq, back = np.unique(found.refined_points[mine], axis=0, return_inverse=True)
    back = back.reshape(-1)
    # Points by their place on a lattice of 1/16 voxel (the refined points lie on one of 1/8).
    fine = np.rint((uniq - np.asarray(grid.lo, dtype=np.float64)) / (np.asarray(grid.spacing) / 16)).astype(np.int64)
    span = np.asarray(grid.shape, dtype=np.int64) * 16 + 1
    place = (fine[:, 0] * span[1] + fine[:, 1]) * span[2] + fine[:, 2]
    key = ("points", reach.digest(), tuple(grid.shape), float(r_max), float(reach.body_radius))
    none = np.zeros(0, dtype=np.int64)
    shown, seen = memo.get(key, (none, none)) if memo is not None else (none, none)
    unobs, obs = np.isin(place, shown), np.isin(place, seen)
    # A point's group: the first cell it fails. A cell with a point seen is decided, and its
    # other points are asked no more (moot): one of them that another cell shares then counts
    # as seen for that cell too (stricter, never laxer: that cell may stay failed). Cells the
    # memo already shows failed need none of their points asked.
    first = np.full(len(uniq), n, dtype=np.int64)
    np.minimum.at(first, back, owner)
    done = np.zeros(n + 1, dtype=bool)
    done[owner[obs[back]]] = True
    moot = ~(unobs | obs) & done[first]
    ask = np.flatnonzero(~(unobs | obs | moot))
    if len(ask):
        result = unobservable_points(reach, uniq[ask], r_max, obstacles, groups=first[ask])
        unobs[ask], obs[ask], moot[ask] = result.unobservable, result.observable, result.moot
        figures["rays_cast"] += int(result.rays)
        if result.proof_queries:
            figures["proof_queries"] = figures.get("proof_queries", 0) + int(result.proof_queries)
        if memo is not None:
            memo[key] = (np.union1d(shown, place[ask][result.unobservable]),
                         np.union1d(seen, place[ask][result.observable]))
    figures["refined_voxels_asked"] = int(len(asked))
    figures["refined_points_asked"] = int(len(ask))
    # A cell is apart when every point of it is shown unobservable; one with a point the
    # budget left open and none seen is not shown.
    failed = np.zeros(n, dtype=bool)
    failed[owner[~unobs[back]]] = True
    seen_any = np.zeros(n, dtype=bool)
    seen_any[owner[(obs | moot)[back]]] = True
    figures["not_shown_voxels"] += int((failed & ~seen_any)[asked].sum())
    return cells[asked[~failed[asked]]].astype(np.int64)  # type: ignore[no-any-return]


def _hole_check(name: str, title: str, hs: HoleSet, free_voxels: int, vv: float, tol: float,
                apart: int = 0) -> CheckResult:
    """``apart``: voxels of this check's holes set apart as unobservable (not in ``hs``)."""
    failing = [h for h in hs.holes if h.reachable and h.volume_m3 > tol]
    reach_v, unreach_v = hs.volume(True), hs.volume(False)
    free_v = free_voxels * vv
    unobs_v = apart * vv
    figures = {"free_volume_m3": free_v,
               "covered_fraction": 1.0 - (reach_v + unreach_v + unobs_v) / free_v if free_v > 0 else 1.0,
               "hole_components": len(hs.holes),
               "hole_voxels": int(len(hs.cells)),
               "hole_volume_m3": reach_v + unreach_v,
               "reachable_hole_volume_m3": reach_v,
               "unreachable_hole_volume_m3": unreach_v,
               "largest_reachable_hole_m3": max((h.volume_m3 for h in hs.holes if h.reachable), default=0.0),
               "failing_holes": len(failing),
               "unobservable_volume_m3": unobs_v}
    where = [dict(h.to_json(), fails=(h.reachable and h.volume_m3 > tol)) for h in hs.holes]
    note = (f"{figures['covered_fraction'] * 100:.4f} % of {free_v:,.0f} m^3 free covered; "
            f"{len(hs.holes)} holes, {reach_v:,.1f} m^3 reachable, {unreach_v:,.1f} m^3 unreachable")
    if apart:
        note += f", {unobs_v:,.1f} m^3 unobservable (not failed)"
    if failing:
        note += f"; {len(failing)} above {tol:g} m^3 (largest {failing[0].volume_m3:,.1f} m^3 at " \
                f"({', '.join(f'{v:.1f}' for v in failing[0].centroid)}))"
    return CheckResult(name, "fail" if failing else "pass", figures, where, note=note)


def _reach_check(found: Scan, scene: Scene, ids: np.ndarray, positions: np.ndarray, vv: float,
                 body_radius: float) -> CheckResult:
    where: list[dict[str, Any]] = []
    for k, s in enumerate(scene.ships):
        if found.ship_cells[k][0] < 0:
            where.append({"ship": s.name, "position": list(s.position),
                          "problem": "drop point has no free voxel near it"})
    for k, c in enumerate(found.robot_cells):
        if c[0] >= 0 and not found.robot_reachable[k]:
            where.append({"robot": int(ids[k]), "position": [float(v) for v in positions[k]],
                          "problem": "placed in free water no ship can reach"})
        elif c[0] < 0 and found.erosion_m > 0:
            # No robot position near it: water thinner than the body, or rock (verify.reach).
            where.append({"robot": int(ids[k]), "position": [float(v) for v in positions[k]],
                          "problem": "placed where its body does not fit (no robot position near it)"})
    pockets_total = found.pockets
    free_v = float(found.free_voxels) * vv
    reach_v = float(found.reachable_voxels) * vv
    figures = {"free_volume_m3": free_v, "reachable_volume_m3": reach_v,
               "unreachable_volume_m3": free_v - reach_v, "unreachable_pockets": pockets_total,
               "ships_without_free_drop_point": sum(1 for w in where if "ship" in w),
               "robots_unreachable": sum(1 for w in where if "robot" in w),
               "body_radius_m": float(body_radius), "erosion_m": float(found.erosion_m),
               "robot_positions_volume_m3": float(found.robot_voxels) * vv}
    note = (f"{reach_v:,.0f} m^3 reachable from the drop points, {free_v - reach_v:,.0f} m^3 in "
            f"{pockets_total} sealed pockets")
    if found.erosion_m > 0:
        note += (f"; a {body_radius:g} m body reaches {figures['robot_positions_volume_m3']:,.0f} m^3 "
                 f"(free space eroded by {found.erosion_m:.3g} m)")
    if where:
        note += f"; {len(where)} problems ({where[0]['problem']})"
    return CheckResult("reachability", "fail" if where else "pass", figures, where, note=note)


def drop_tolerance(scene: Scene) -> float:
    """How far a first robot, or a path's first waypoint, may lie from its ship's drop point
    [m]: 3 placement sigma, at least 1 mm."""
    return max(1e-3, 3.0 * float(scene.noise.placement_sigma))


def _roots(placed: list[RobotRecord], positions: np.ndarray, radii: np.ndarray, ships: np.ndarray,
           obstacles: Obstacles, tol: float) -> tuple[np.ndarray, str]:
    first = [k for k, r in enumerate(placed) if r.index == 1]
    if first:
        at_ship = [k for k in first if _at_drop_point(placed[k], ships, tol)]
        return (np.array(at_ship, dtype=np.int64),
                f"index == 1 at the ship's drop point (within {tol:g} m)")
    roots: set[int] = set()
    for s in ships:
        d = np.linalg.norm(positions - s, axis=1)
        near = np.flatnonzero(d <= radii)
        if len(near):
            ok = ~obstacles.blocked(np.broadcast_to(s, (len(near), 3)), positions[near])
            roots.update(int(k) for k in near[ok])
    return np.array(sorted(roots), dtype=np.int64), "within own r_dc of a ship, on a safe segment"


def _reach_robots(name: str, what: str, hops: np.ndarray, ids: np.ndarray, positions: np.ndarray,
                  net: dict[str, Any], *, enforced: bool) -> CheckResult:
    bad = np.flatnonzero(hops < 0)
    where = [{"robot": int(ids[k]), "position": [float(v) for v in positions[k]]} for k in bad]
    figures = dict(net, failing=int(len(bad)),
                   max_hops=int(hops.max()) if len(hops) and (hops >= 0).any() else None)
    if not len(net["roots"]) and len(ids):
        note = f"no root robot: none of {len(ids)} robots {what}"
    else:
        note = f"{len(ids) - len(bad)} of {len(ids)} robots {what}"
    if len(bad):
        note += f"; failing ids {', '.join(str(int(ids[k])) for k in bad[:10])}" + (" ..." if len(bad) > 10 else "")
    return CheckResult(name, "fail" if len(bad) else "pass", figures, where, enforced=enforced, note=note)


def _safe_paths(deployment: Deployment, obstacles: Obstacles,
                ws: Workspace) -> tuple[CheckResult, list[PathFailure]]:
    routes: list[tuple[int, np.ndarray]] = []
    for r in deployment.robots:
        if r.position is None:
            continue
        routes.append((r.id, np.array(list(r.path) + [r.position], dtype=float)))
    failures = path_failures(routes, obstacles, ws.min, ws.max)
    segments = sum(len(p) - 1 for _, p in routes)
    figures = {"robots": len(routes), "segments": segments, "failures": len(failures),
               "robots_failing": len({f.robot for f in failures})}
    note = f"{segments} segments of {len(routes)} robots"
    if failures:
        f = failures[0]
        at = "final position" if f.segment is None else f"segment {f.segment}"
        note += f"; {len(failures)} unsafe (first: robot {f.robot} {at}, {f.problem})"
    else:
        note += ", all safe"
    return CheckResult("safe_paths", "fail" if failures else "pass", figures,
                       [f.to_json() for f in failures], note=note), failures
