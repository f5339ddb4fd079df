"""The one place that wires a run: scene -> engine -> verifier -> repair -> outputs.

Read top to bottom: :func:`load` reads a scene file and checks its geometry; :func:`deploy`
runs the engine, verifies what it made, sends robots to the holes the verifier found (the
repair loop) and verifies again, streaming every event to a Rerun recording when asked;
:func:`write_outputs` writes the deployment, the verdict and the figure. The command line
(:mod:`uwcover.cli`) parses flags, calls these and prints; a notebook calls the same.

The verifier is the independent package :mod:`verify`: the pipeline hands it the deployment
record and the scene, as any other tool would, and takes back a verdict.
"""
from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from uwcover import deployment as deployment_io
from uwcover.deployment import Deployment
from uwcover.files import publish, referenced_files_sha256, write_text
from uwcover.geometry.validate import check_scene
from uwcover.geometry.world import World
from uwcover.scene import Scene, load_scene
from uwcover.sim.engine import Engine
from uwcover.sim.sensors import Sensors

Log = Callable[[str], None]
#: Hole points the repair loop sends per hole, at most (see :func:`hole_points`).
POINTS_PER_HOLE = 64
#: Verify-and-repair rounds of a default run, at most; a run stops earlier when it is
#: verified, when the fleet is spent or when no robot can be sent.
DEFAULT_REPAIR_ROUNDS = 10
#: Points of reachable water handed to the repair with the hole points, about (see
#: :func:`water_points`).
WATER_POINTS = 8000
#: What ``literal`` turns off: every departure from the paper's Algorithm 1 that the engine
#: makes by default (the verifier-driven repair is turned off too).
LITERAL = {"sensing.wall_probes": False, "policy.correct_arrival": False, "faults.relink": False}


def load(path: str | Path) -> Scene:
    """Read the scene file at ``path`` and check what needs its geometry (mesh files, ships
    inside obstacles). Raises :class:`~uwcover.errors.InputError`."""
    scene = load_scene(path)
    check_scene(scene)
    return scene


@dataclass
class RepairRound:
    """One verify-and-repair round: what was sent where."""

    points: int               # hole points handed to the engine
    line_of_sight: bool       # line-of-sight holes (else geometric holes)
    robots_sent: int


@dataclass
class RunResult:
    """What :func:`deploy` made: the deployment record, the verdict (``None`` unverified),
    the repair rounds, and wall times [s] of the engine and the verifier."""

    scene: Scene
    deployment: Deployment
    verdict: object | None = None
    rounds: list[RepairRound] = field(default_factory=list)
    engine_s: float = 0.0
    verify_s: float = 0.0
    literal: bool = False
    stopped: str = ""         # why the run ended, in words (see :func:`deploy`)

    @property
    def passed(self) -> bool | None:
        """The verdict, or ``None`` when the run was not verified."""
        return None if self.verdict is None else bool(self.verdict.passed)

    def __repr__(self) -> str:
        dep = self.deployment
        placed = sum(r.status == "placed" for r in dep.robots)
        verdict = "not verified" if self.verdict is None else (
            "PASS" if self.verdict.passed else f"FAIL ({', '.join(self.verdict.failed_checks)})")
        return (f"RunResult(scene={self.scene.name!r}, seed={dep.seed}, status={dep.status!r}, "
                f"placed={placed}, repair_rounds={len(self.rounds)}, verdict={verdict})")


def deploy(scene: Scene, *, verify: bool = True, repair: bool = True,
           repair_rounds: int = DEFAULT_REPAIR_ROUNDS, resolution: float = 1.0,
           record: str | Path | object | None = None, literal: bool = False,
           log: Log | None = None, progress=None, coarse: bool = False) -> RunResult:
    """Run the engine on ``scene``; verify the result at ``resolution`` [m] voxels; with
    ``repair`` (the default), send robots to the reachable holes (geometric first, then line
    of sight) and verify again, until the verdict passes, the fleet is spent, no robot can be
    sent, or ``repair_rounds`` rounds are done. ``literal``: the paper's Algorithm 1 alone
    (:data:`LITERAL` off, no repair), to show what it leaves. ``result.stopped`` says why the
    run ended.

    ``record``: a ``.rrd`` path, or a :class:`~uwcover.sinks.recording.Recorder` (live
    viewers), or ``None``. ``log(line)`` receives the run's progress as text lines;
    ``progress(stage, fraction)`` the verifier's, during each verification.
    """
    say = log or (lambda line: None)
    if verify:  # before the engine runs: voxels too coarse for the fleet judge nothing
        from uwcover_verify.resolution import check_resolution, fleet_radii

        check_resolution(scene, fleet_radii(scene), resolution, coarse=coarse, certify=False,
                         flag="resolution", escape="coarse=True")
    if literal:
        scene, repair = scene.with_(**LITERAL) if scene.source is not None else scene, False
    if repair and not verify:
        raise ValueError("repair needs the verifier (verify=True); pass repair=False")
    recorder = _recorder(scene, record)
    try:
        world = World(scene)
        if scene.policy.frontier == "blueprint":
            say("planning the blueprint (the box and the fleet; once per process)")
        t0 = time.perf_counter()  # the engine's time includes a blueprint's planning
        engine = Engine(scene, recorder, sensors=Sensors(world, scene.noise, np.random.default_rng(scene.seed)))
        dep = engine.run()
        result = RunResult(scene, dep, engine_s=time.perf_counter() - t0, literal=literal)
        say(summary(dep, result.engine_s))
        result.stopped = "not verified"
        if verify:
            result.verdict = _verify(result, say, resolution, progress, coarse)
            result.stopped = "verified" if result.verdict.passed else "not repaired"
            line_of_sight = False  # set once geometric holes are left to the line-of-sight rounds
            water_cache: dict = {}  # the reachable water's blocks, the same for every round
            while repair and not result.verdict.passed:
                if len(result.rounds) >= repair_rounds:
                    result.stopped = f"{repair_rounds} repair rounds done"
                    break
                if all(s.dropped >= s.robots for s in result.deployment.ships):
                    result.stopped = "the fleet is spent"
                    break
                # Geometric holes first (Theorem 4); then the holes behind obstacles (which
                # hold the geometric ones: water no sphere holds no robot sees). When no robot
                # can be sent to the geometric holes, the line-of-sight round tries them too.
                see = line_of_sight or not any(h.reachable for h in result.verdict.holes.holes)
                points, weights = hole_points(result.verdict, line_of_sight=see, weights=True)
                if len(points) == 0:
                    result.stopped = "no reachable hole to send a robot to"
                    break
                water = water_points(result.verdict, points, max_range(scene), cache=water_cache)
                dropped = _dropped(result.deployment)
                t0 = time.perf_counter()
                result.deployment = engine.repair(points, see=see, water=water, weights=weights)
                result.engine_s += time.perf_counter() - t0
                sent = _dropped(result.deployment) - dropped
                result.rounds.append(RepairRound(len(points), see, sent))
                kind = "line-of-sight holes" if see else "holes"
                say(f"repair round {len(result.rounds)}: {len(points)} points in {kind}, {sent} robots sent")
                if sent == 0:
                    if not see and result.verdict.los_holes is not None:
                        line_of_sight = True
                        continue
                    result.stopped = "no robot can reach the holes left"
                    break
                result.verdict = _verify(result, say, resolution, progress, coarse)
                result.stopped = "verified" if result.verdict.passed else result.stopped
            if result.rounds:
                n = len(result.rounds)
                say(f"after {n} repair round{'s' if n > 1 else ''}:")
                say(summary(result.deployment, result.engine_s))
            if recorder is not None:
                from uwcover_verify.record import log_verdict

                log_verdict(recorder.stream, result.verdict, prefix="world/verify")  # in the 3D view
        say(outcome(result))
    finally:
        if recorder is not None:
            recorder.close()
    return result


def _recorder(scene: Scene, record):
    if record is None:
        return None
    if isinstance(record, (str, Path)):
        from uwcover.sinks.recording import Recorder

        return Recorder(scene, rrd=Path(record))
    return record


def _dropped(dep: Deployment) -> int:
    return sum(s.dropped for s in dep.ships)


def _verify(result: RunResult, say: Log, resolution: float, progress=None, coarse: bool = False):
    import uwcover_verify as verify

    t0 = time.perf_counter()
    verdict = verify.check(result.deployment, result.scene, resolution=resolution, progress=progress,
                           coarse=coarse)
    wall = time.perf_counter() - t0
    result.verify_s += wall
    say(f"verified in {wall:.2f} s: {'pass' if verdict.passed else 'FAIL'}"
        + ("" if verdict.passed else f" ({', '.join(verdict.failed_checks)})"))
    return verdict


def hole_points(verdict, line_of_sight: bool = False, per_hole: int = POINTS_PER_HOLE,
                weights: bool = False):
    """Points for the repair loop: for each reachable hole (geometric, or line-of-sight
    ones), largest first, up to ``per_hole`` of its voxel centres (for a voxel the
    verifier's refinement found unseen, its unseen sub-centre), the one nearest its
    centroid first, then spread over the hole (farthest-point order, so a thin shadow sheet
    gets points along its length). ``(k, 3) float`` [m]; with ``weights``, also the water
    each point stands for, ``(k,) float`` [m^3] (its hole's volume shared by its points)."""
    hs = verdict.los_holes if line_of_sight else verdict.holes
    if hs is None:
        return (np.zeros((0, 3)), np.zeros(0)) if weights else np.zeros((0, 3))
    centres = hs.centres
    witness = getattr(verdict, "los_witness", None) if line_of_sight else None
    if witness is not None and len(witness[0]):
        # A voxel the refinement found unseen has its centre seen: the sub-centre no robot
        # sees stands for it, or the repair would serve the centre and change nothing.
        wkey = np.ravel_multi_index(np.asarray(witness[0], dtype=np.int64).T, verdict.grid.shape)
        order = np.argsort(wkey)
        hkey = np.ravel_multi_index(np.asarray(hs.cells, dtype=np.int64).T, verdict.grid.shape)
        at = np.clip(np.searchsorted(wkey[order], hkey), 0, len(order) - 1)
        hit = wkey[order][at] == hkey
        centres = centres.copy()
        centres[hit] = witness[1][order[at[hit]]]
    points, shares = [], []
    for k, hole in enumerate(hs.holes):
        if not hole.reachable:
            continue
        mine = centres[hs.component == k]
        picked = [int(np.argmin(np.linalg.norm(mine - np.array(hole.centroid), axis=1)))]
        far = np.linalg.norm(mine - mine[picked[0]], axis=1)
        while len(picked) < min(per_hole, len(mine)) and far.max() > 0:
            picked.append(int(np.argmax(far)))
            far = np.minimum(far, np.linalg.norm(mine - mine[picked[-1]], axis=1))
        points.extend(mine[picked])
        if weights:
            shares.extend([hole.volume_m3 / len(picked)] * len(picked))
    out = np.array(points, dtype=float).reshape(-1, 3)
    return (out, np.array(shares, dtype=float)) if weights else out


def max_range(scene: Scene) -> float:
    """The largest r_dc [m] of the scene's robots (0 without robots)."""
    return max((spec.r_dc for ship in scene.ships for spec in ship.robots), default=0.0)


def water_points(verdict, points: np.ndarray, within: float, limit: int = WATER_POINTS,
                 cache: dict | None = None):
    """Reachable water for the repair, from the verifier's reachable robot positions
    (``verdict.reach``): the grid cut into blocks of k voxels per axis, one point per piece
    of reachable water in a block, and which pieces touch
    (:meth:`uwcover_verify.reach.ReachMap.blocks`: the water between two points, however it
    winds, not a straight line), k the smallest that leaves at most about ``limit`` points
    within ``within`` [m] of ``points (p, 3)`` [m], and only those. ``cache``: a dict kept
    over the rounds of one run (the reachable positions do not change). Returns a
    :class:`~uwcover.algorithm.repair.Water` (with ``trace``: the chain of robot positions
    between two joined points, :meth:`~uwcover_verify.reach.ReachMap.path`), or ``None`` when the verdict has no map of the
    reachable positions or the grid is too large for one (the repair then keeps to straight
    segments between its candidates)."""
    from uwcover.algorithm.repair import Water

    reach = getattr(verdict, "reach", None)
    if reach is None or not len(points):
        return None
    from scipy.spatial import cKDTree

    cache = {} if cache is None else cache
    tree = cKDTree(np.asarray(points, dtype=float).reshape(-1, 3))
    total = cache.get("count")
    if total is None:
        total = cache["count"] = reach.count()
    step = max(2, int(round((total / max(limit, 1)) ** (1 / 3))))
    while True:
        if step not in cache:
            cache[step] = reach.blocks(step)
        cells, pairs = cache[step]
        if not len(cells):
            return None
        centres = reach.grid.centres(cells)
        near, _ = tree.query(centres, distance_upper_bound=within)
        keep = np.isfinite(near)
        if keep.sum() <= 1.5 * limit:
            break
        step += 1
    renum = np.cumsum(keep) - 1
    pairs = pairs[keep[pairs].all(axis=1)] if len(pairs) else pairs
    grid = reach.grid

    def trace(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        # Two joined points lie in touching pieces of neighbouring blocks: a chain of robot
        # positions joins them inside those blocks (a pad of one block keeps it).
        cells = reach.path(grid.cell_of(a)[0], grid.cell_of(b)[0], pad=step)
        return grid.centres(cells) if len(cells) else np.zeros((0, 3))

    return Water(centres[keep], renum[pairs] if len(pairs) else np.zeros((0, 2), dtype=np.int64), trace)


def outcome(result: RunResult) -> str:
    """One line: which run it was and why it stopped."""
    kind = "literal Algorithm 1" if result.literal else "deploy, verify and repair"
    n = len(result.rounds)
    rounds = f", {n} repair round{'s' if n != 1 else ''}" if n else ""
    return f"run               {kind}{rounds}: stopped because {result.stopped}" if result.stopped != "verified" \
        else f"run               {kind}{rounds}: verified"


def summary(dep: Deployment, wall_s: float) -> str:
    """The short run summary ``uwcover run`` prints."""
    dropped = _dropped(dep)
    moved = sum(1 for r in dep.robots if r.status != "in_ship" and r.host is not None)
    broken = sum(1 for r in dep.robots if r.status == "broken")
    lines = [
        f"status            {dep.status} ({dep.frontier_left} frontierPoints left)",
        f"robots dropped    {dropped} of {sum(s.robots for s in dep.ships)}"
        + "".join(f"  [{s.name}: {s.dropped}]" for s in dep.ships),
        f"robots moved      {moved}" + (f"  ({broken} broken)" if broken else ""),
        f"mission time      {dep.mission_time_s:.0f} s (simulated)",
        f"pings             {dep.pings.get('total', 0)}  (neighbour {dep.pings.get('neighbor', 0)}, "
        f"broadcast {dep.pings.get('broadcast', 0)}, report {dep.pings.get('report', 0)}, "
        f"repair {dep.pings.get('repair', 0)}; reports with no route back: {dep.reports_lost})",
        f"wall time         {wall_s:.2f} s",
    ]
    return "\n".join(lines)


def write_outputs(result: RunResult, out: Path, *, plot: bool = True) -> list[Path]:
    """Publish ``out/deployment.json``, ``out/verdict.json`` (when verified) and
    ``out/figure.png`` (with ``plot``) together (:func:`uwcover.files.publish`: staged, then
    renamed into place, so an interrupted call leaves the previous files as they were); a
    recording already in ``out`` is left alone. Returns the paths written, in that order."""
    if result.deployment.files_sha256 is None:
        result.deployment.files_sha256 = referenced_files_sha256(result.scene) or None
    writers = {"deployment.json": lambda p: deployment_io.write(result.deployment, p, relative_to=out)}
    if result.verdict is not None:
        writers["verdict.json"] = lambda p: write_text(
            p, json.dumps(result.verdict.to_json(), indent=1, allow_nan=False) + "\n")
    if plot:
        from uwcover.sinks.figure import plot_deployment

        writers["figure.png"] = lambda p: plot_deployment(result.deployment, result.scene, p,
                                                          verdict=result.verdict)
    return publish(out, writers, names=tuple(writers))
