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
from typing import TYPE_CHECKING, Any, Callable, Literal, overload

import numpy as np

from uwcover import deployment as deployment_io
from uwcover.deployment import Deployment
from uwcover.files import publish, referenced_files_sha256, write_text
from uwcover.geometry.validate import check_scene
from uwcover.geometry.world import World
from uwcover.scene import Scene, load_scene
from uwcover.sim.engine import Engine
from uwcover.sim.sensors import Sensors

if TYPE_CHECKING:  # for the annotations only
    from uwcover.algorithm.repair import Water
    from uwcover.sinks.recording import Recorder
    from uwcover_verify.check import Progress
    from uwcover_verify.verdict import Verdict

Log = Callable[[str], None]
#: Hole points the repair loop sends per hole, at most (see :func:`hole_points`).
POINTS_PER_HOLE = 64
#: Verify-and-repair rounds of a default run, at most; a run stops earlier when it is
#: verified, when the fleet is spent or when no robot can be sent.
DEFAULT_REPAIR_ROUNDS = 10
#: Repair rounds in a row that may send robots and leave the water the repair is after (the
#: failing holes' volume) no smaller before the run stops: the repair pays robots for
#: progress, not for rounds (a relay chain still under way gets this many rounds to arrive).
STALL_ROUNDS = 2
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
    verdict: Verdict | None = None
    rounds: list[RepairRound] = field(default_factory=list)
    engine_s: float = 0.0
    verify_s: float = 0.0
    literal: bool = False
    stopped: str = ""         # why the run ended, in words (see :func:`deploy`)
    recording: Path | None = None   # the .rrd written, when ``record`` was a path

    def _repr_html_(self) -> str:
        from uwcover.sinks.html import run_html

        return run_html(self)

    def show(self, **size: int) -> object:
        """The recording in a notebook, as Rerun's viewer widget (:func:`uwcover.show`)."""
        from uwcover.sinks.notebook import show

        return show(self, **size)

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
           record: str | Path | Recorder | None = None, literal: bool = False,
           log: Log | None = None, progress: Progress | None = None, coarse: bool = False,
           client: Any = None) -> RunResult:
    """Run the engine on ``scene``; verify the result at ``resolution`` [m] voxels; with
    ``repair`` (the default), send robots to the reachable holes (geometric first, then line
    of sight) and verify again, until the verdict passes, the fleet is spent, no robot can be
    sent, ``repair_rounds`` rounds are done, or :data:`STALL_ROUNDS` rounds in a row sent
    robots and left the failing holes no smaller (by a voxel) than before them. ``literal``:
    the paper's Algorithm 1 alone (:data:`LITERAL` off, no repair), to show what it leaves.
    ``result.stopped`` says why the run ended.

    ``record``: a ``.rrd`` path, or a :class:`~uwcover.sinks.recording.Recorder` (live
    viewers), or ``None``. ``log(line)`` receives the run's progress as text lines;
    ``progress(stage, fraction)`` the verifier's, during each verification. ``client``: a
    ``distributed.Client``: each verification's slabs run on its cluster (the ``client`` of
    :func:`verify.check`), with the same verdict.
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
        result = RunResult(scene, dep, engine_s=time.perf_counter() - t0, literal=literal,
                           recording=Path(record) if isinstance(record, (str, Path)) else None)
        say(summary(dep, result.engine_s))
        result.stopped = "not verified"
        if verify:
            observed: dict[Any, Any] = {}  # the verifier's observability, decided once for the run's rounds
            result.verdict = _verify(result, say, resolution, progress, coarse, client, observed)
            result.stopped = "verified" if result.verdict.passed else "not repaired"
            line_of_sight = False  # set once geometric holes are left to the line-of-sight rounds
            water_cache: dict[str | int, Any] = {}  # the reachable water's blocks, the same for every round
            best, stalled = None, 0  # the least failing volume seen [m^3], rounds since it fell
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
                if best is None or best[0] != see:   # a new kind of hole: progress counts from here
                    best, stalled = (see, failing_volume(result.verdict, see)), 0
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
                result.verdict = _verify(result, say, resolution, progress, coarse, client, observed)
                result.stopped = "verified" if result.verdict.passed else result.stopped
                if result.verdict.passed:
                    continue
                left = failing_volume(result.verdict, see)
                vv = result.verdict.grid.voxel_volume
                say(f"repair round {len(result.rounds)} left {left:,.1f} m^3 of failing "
                    f"{'line-of-sight ' if see else ''}holes")
                if left <= best[1] - vv:   # at least a voxel less: progress
                    best, stalled = (see, left), 0
                else:
                    stalled += 1
                    if stalled >= STALL_ROUNDS:
                        n = len(result.rounds)
                        spent = sum(r.robots_sent for r in result.rounds[-stalled:])
                        when = f"after round {n - stalled}" if n > stalled else "before the repair"
                        result.stopped = (f"no progress: repair rounds {n - stalled + 1}-{n} sent {spent} robots "
                                          f"and left {left:,.1f} m^3 of {'line-of-sight ' if see else ''}holes "
                                          f"(the least, {best[1]:,.1f} m^3, {when})")
                        break
            if result.rounds:
                n = len(result.rounds)
                say(f"after {n} repair round{'s' if n > 1 else ''}:")
                say(summary(result.deployment, result.engine_s))
            if recorder is not None:
                recorder.verdict(result.verdict)   # in the 3D view and the "Verdict" panel
        say(outcome(result))
    finally:
        if recorder is not None:
            recorder.close()
    return result


def _recorder(scene: Scene, record: str | Path | Recorder | None) -> Recorder | None:
    if record is None:
        return None
    if isinstance(record, (str, Path)):
        from uwcover.sinks.recording import Recorder

        return Recorder(scene, rrd=Path(record))
    return record


def _dropped(dep: Deployment) -> int:
    return sum(s.dropped for s in dep.ships)


def _verify(result: RunResult, say: Log, resolution: float, progress: Progress | None = None,
            coarse: bool = False, client: Any = None, observed: dict[Any, Any] | None = None) -> Verdict:
    import uwcover_verify as verify

    t0 = time.perf_counter()
    verdict = verify.check(result.deployment, result.scene, resolution=resolution, progress=progress,
                           coarse=coarse, client=client, observed=observed)
    wall = time.perf_counter() - t0
    result.verify_s += wall
    say(f"verified in {wall:.2f} s: {'pass' if verdict.passed else 'FAIL'}"
        + ("" if verdict.passed else f" ({', '.join(verdict.failed_checks)})"))
    return verdict


@overload
def hole_points(verdict: Verdict, line_of_sight: bool = False, per_hole: int = POINTS_PER_HOLE,
                weights: Literal[False] = False) -> np.ndarray: ...


@overload
def hole_points(verdict: Verdict, line_of_sight: bool = False, per_hole: int = POINTS_PER_HOLE, *,
                weights: Literal[True]) -> tuple[np.ndarray, np.ndarray]: ...


def hole_points(verdict: Verdict, line_of_sight: bool = False, per_hole: int = POINTS_PER_HOLE,
                weights: bool = False) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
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
        # numpy's stubs give ravel_multi_index of any integer array one intp; a (3, m) array
        # of indices gives (m,) keys.
        wkey: np.ndarray = np.ravel_multi_index(np.asarray(witness[0], dtype=np.int64).T, verdict.grid.shape)  # type: ignore[assignment]
        order = np.argsort(wkey)
        hkey: np.ndarray = np.ravel_multi_index(np.asarray(hs.cells, dtype=np.int64).T, verdict.grid.shape)  # type: ignore[assignment]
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


def failing_volume(verdict: Verdict, line_of_sight: bool) -> float:
    """The water a repair round is after [m^3]: the reachable holes (line-of-sight ones with
    ``line_of_sight``) that fail the verdict (over its hole tolerance)."""
    hs = verdict.los_holes if line_of_sight else verdict.holes
    if hs is None:
        return 0.0
    tol = float(verdict.inputs.get("hole_tolerance_m3", 0.0))
    return float(sum(h.volume_m3 for h in hs.holes if h.reachable and h.volume_m3 > tol))


def max_range(scene: Scene) -> float:
    """The largest r_dc [m] of the scene's robots (0 without robots)."""
    return max((spec.r_dc for ship in scene.ships for spec in ship.robots), default=0.0)


def water_points(verdict: Verdict, points: np.ndarray, within: float, limit: int = WATER_POINTS,
                 cache: dict[str | int, Any] | None = None) -> Water | None:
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
    writers: dict[str, Callable[[Path], object]] = {
        "deployment.json": lambda p: deployment_io.write(result.deployment, p, relative_to=out)}
    if result.verdict is not None:
        # result.verdict is not None here, but mypy does not carry that into the lambda
        writers["verdict.json"] = lambda p: write_text(
            p, json.dumps(result.verdict.to_json(), indent=1, allow_nan=False) + "\n")  # type: ignore[union-attr]
    if plot:
        from uwcover.sinks.figure import plot_deployment

        writers["figure.png"] = lambda p: plot_deployment(result.deployment, result.scene, p,
                                                          verdict=result.verdict)
    return publish(out, writers, names=tuple(writers))
