"""Honest fidelity numbers against Kim 2021 (issue 9): the README's "Fidelity to the paper".

    PYTHONPATH=. python bench/fidelity.py [--estimate-seeds 200] [--seeds 50] [--resamples 10000]

Prints four Markdown sections, each with the command that made it:

1. Robots needed in the obstacle-free box (Section 4.1; the paper: 32): ``uwcover
   estimate``'s code path (:func:`uwcover.sweep.studies.estimate`: the scene with its
   obstacles removed and a supply no ship exhausts, :func:`uwcover.analysis.estimate.open_scene`)
   on ``scenes/paper-open.toml`` for every policy of :data:`uwcover.scene.POLICIES`, seeds
   scene.seed + 0 .. N-1: median, min, max, quartiles, IQR and a bootstrap 95 % interval
   on the median (percentile bootstrap, ``numpy.random.default_rng(0)``, ``--resamples``).
2. Mission time against ``delays.ack_timeout_s`` in {0, 10, 30, 60} s (the paper: 966 s on
   its obstacle scene), on ``scenes/paper.toml`` and ``scenes/paper-open.toml`` as they are,
   engine alone (``pipeline.deploy(verify=False, repair=False)``, what ``uwcover stats``
   runs), with the arrival reports lost per run (``reports_lost``) and the paired change
   against 0 s.
3. Line 19: how often a ship dropped its whole load (where the literal loop, which stops at
   i == N^s before dropping n_{N^s}, would drop one robot less), and how many robots were
   dropped by a ship after its search had once found no frontierPoint (where "until I^s
   finds no frontierPoint" read as "stop for good" would end that ship earlier).
4. Broadcast pings: the engine's ``component_size`` per arrival against the paper's
   |V(I^s)| (which "increases from 1 to sum N^s": the robots deployed so far), and the
   per-ship reading (robots of the arriving robot's ship), from the same runs' events.

Deterministic: every run is seeded, the bootstrap too.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

ACK_TIMEOUTS = (0.0, 10.0, 30.0, 60.0)
SCENES = ("paper", "paper-open")
PAPER_ROBOTS, PAPER_MISSION_S, PAPER_MOVED = 32, 966, 18


def scene_file(name: str) -> Path:
    return ROOT / "scenes" / f"{name}.toml"


def bootstrap_median_ci(values, resamples: int, seed: int = 0) -> tuple[float, float]:
    """Percentile bootstrap 95 % interval of the median of ``values``."""
    v = np.asarray(values, dtype=float)
    rng = np.random.default_rng(seed)
    medians = np.median(v[rng.integers(0, len(v), size=(resamples, len(v)))], axis=1)
    lo, hi = np.percentile(medians, [2.5, 97.5])
    return float(lo), float(hi)


def md(head: list[str], body: list[list]) -> str:
    def cell(x):
        if isinstance(x, float):
            return f"{x:g}" if x == int(x) else f"{x:.1f}"
        return str(x)

    return "\n".join(["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
                     + ["| " + " | ".join(cell(x) for x in row) + " |" for row in body])


# -- 1. robots in the obstacle-free box ----------------------------------------------------

def robots_needed(seeds: int, resamples: int) -> str:
    from uwcover.pipeline import load
    from uwcover.scene import POLICIES
    from uwcover.sweep.studies import estimate

    scene = load(scene_file("paper-open"))
    body = []
    for policy in POLICIES:
        est = estimate(scene, seeds, policy)
        c = np.array(est.counts, dtype=float)
        q25, q50, q75 = np.percentile(c, [25, 50, 75])
        lo, hi = bootstrap_median_ci(c, resamples)
        body.append([policy, len(c), q50, f"{lo:g} to {hi:g}", int(c.min()), int(c.max()), q25, q75, q75 - q25,
                     f"{np.mean(c <= PAPER_ROBOTS):.0%}", f"{np.mean(c == PAPER_ROBOTS):.0%}",
                     float(np.median(est.mission_times)), est.exhausted])
    cmd = f"PYTHONPATH=. python bench/fidelity.py --estimate-seeds {seeds} --resamples {resamples}"
    return "\n".join([
        f"### Robots needed without obstacles (Section 4.1; the paper: {PAPER_ROBOTS})", "",
        f"Command: `{cmd}` (section 1; the runs are `uwcover estimate scenes/paper-open.toml "
        f"--seeds {seeds} --policy all`'s). Seeds {scene.seed}..{scene.seed + seeds - 1}; bootstrap: "
        f"{resamples:,} resamples, `numpy.random.default_rng(0)`, percentile interval.", "",
        md(["policy", "seeds", "median", "95 % CI of the median", "min", "max", "q25", "q75", "IQR",
            f"seeds <= {PAPER_ROBOTS}", f"seeds = {PAPER_ROBOTS}", "median mission [s]", "ran out"], body)])


# -- 2 and 3. mission time against the ack timeout, line 19 ---------------------------------

def deploy_rows(name: str, seeds: int, ack: float) -> list[dict]:
    """The engine alone, as ``uwcover stats`` runs it, with ``delays.ack_timeout_s = ack``."""
    from uwcover.pipeline import deploy, load
    from uwcover.sweep.task import result_columns

    base = load(scene_file(name)).with_(**{"delays.ack_timeout_s": float(ack)})
    rows = []
    for k in range(seeds):
        result = deploy(base.with_(seed=base.seed + k), verify=False, repair=False)
        row = result_columns(result)
        row["seed"] = base.seed + k
        row["full_ships"] = sum(s.dropped == len(spec.robots) for s, spec in zip(result.deployment.ships, base.ships))
        rows.append(row)
    return rows


def mission_times(seeds: int) -> tuple[str, dict]:
    body, by = [], {}
    for name in SCENES:
        for ack in ACK_TIMEOUTS:
            by[name, ack] = rows = deploy_rows(name, seeds, ack)
        zero = np.array([r["mission_time_s"] for r in by[name, 0.0]])
        for ack in ACK_TIMEOUTS:
            rows = by[name, ack]
            t = np.array([r["mission_time_s"] for r in rows])
            lost = np.array([r["reports_lost"] for r in rows])
            q25, q75 = np.percentile(t, [25, 75])
            body.append([name, ack, len(rows), float(np.median(t)), f"{q25:g} to {q75:g}", float(t.min()), float(t.max()),
                         float(np.median(t - zero)), float(np.median(lost)), float(np.mean(lost)), int(lost.max()),
                         f"{int(np.sum(lost > 0))}/{len(rows)}", float(np.median(lost * ack)),
                         float(np.median([r["robots_moved"] for r in rows])),
                         float(np.median([r["robots_dropped"] for r in rows]))])
    cmd = f"PYTHONPATH=. python bench/fidelity.py --seeds {seeds}"
    text = "\n".join([
        f"### Mission time against the ack timeout (Section 4; the paper: {PAPER_MISSION_S} s, "
        f"{PAPER_MOVED} robots moved, on its obstacle scene)", "",
        f"Command: `{cmd}` (section 2). The scene files as they are with `delays.ack_timeout_s` set, "
        f"seeds scene.seed + 0..{seeds - 1}, the engine alone (`uwcover stats`'s runs). Mission time: "
        "simulated time of the last arrival. \"Paired change\": median over seeds of (mission at this "
        "timeout - mission at 0 s, same seed). \"Waited\": reports lost x timeout, the ship's idle time.", "",
        md(["scene", "ack_timeout_s", "seeds", "mission median [s]", "q25 to q75", "min", "max",
            "paired change vs 0 s [s]", "reports lost: median", "mean", "max", "runs losing one",
            "waited: median [s]", "robots moved: median", "dropped: median"], body)])
    return text, by


def line19(by: dict, probes: dict) -> str:
    body = []
    for name in SCENES:
        rows = by[name, 30.0]
        full = [r["full_ships"] for r in rows]
        late = [p["late_drops"] for p in probes[name]]
        waits = [p["waits"] for p in probes[name]]
        body.append([name, len(rows), f"{sum(f > 0 for f in full)}/{len(rows)}",
                     sum(r["status"] == "out_of_robots" for r in rows),
                     f"{sum(w > 0 for w in waits)}/{len(waits)}", float(np.median(waits)),
                     f"{sum(x > 0 for x in late)}/{len(late)}", float(np.median(late)), int(max(late))])
    return "\n".join([
        "### Line 19: the last robot and the stop rule", "",
        "Same runs (ack_timeout_s = 30 s). \"Ships at full load\": runs where a ship dropped all its "
        "N^s robots, the only runs where the literal loop (it stops once i == N^s, before dropping "
        "n_{N^s}^s) drops one robot fewer than the engine. \"Dropped after a wait\": robots a ship "
        "dropped after one of its searches had found no frontierPoint while another ship's robot "
        "was still moving (the engine waits for that arrival; a stop for good would not drop them). "
        "\"Waits\": searches of a ship that found no frontierPoint and left it waiting.", "",
        md(["scene", "seeds", "runs with a ship at full load", "runs out of robots",
            "runs where a ship waited", "waits per run: median",
            "runs with drops after a wait", "drops after a wait: median", "max"], body)])


# -- 4. broadcast pings ---------------------------------------------------------------------

def probe_run(scene) -> dict:
    """One engine run as ``pipeline.deploy`` makes it, watched: the events, and whether a ship's
    search came up empty before one of its later drops."""
    from uwcover.events import Arrived, Dropped, EdgeAdded
    from uwcover.geometry.world import World
    from uwcover.sim.engine import Engine
    from uwcover.sim.sensors import Sensors

    class Watched(Engine):
        def _ready(self, ship):
            super()._ready(ship)
            if ship.waiting:
                waited.add(ship.idx)
                waits[0] += 1

    waited: set[int] = set()
    events: list = []
    late, waits = [0], [0]

    def on_event(e):
        if type(e) is Dropped and e.ship in waited:
            late[0] += 1
        if type(e) in (Arrived, Dropped, EdgeAdded):
            events.append(e)

    engine = Watched(scene, on_event, sensors=Sensors(World(scene), scene.noise, np.random.default_rng(scene.seed)))
    dep = engine.run()
    return {"dep": dep, "events": events, "late_drops": late[0], "waits": waits[0]}


def broadcast_counts(run: dict) -> dict:
    """Broadcast pings of one run three ways, from its events: the engine's rule recomputed
    (size of the arriving robot's component of the graph, edges either way), the paper's
    |V(I^s)| as "1 + 2 + ... + sum N^s" (robots deployed so far), and per ship."""
    from uwcover.events import Arrived, Dropped, EdgeAdded

    parent: dict[int, int] = {}
    size: dict[int, int] = {}

    def find(a):
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a

    def add(a):
        if a not in parent:
            parent[a], size[a] = a, 1

    ship_of, placed_of_ship = {}, {}
    engine_rule = paper_all = paper_ship = 0
    for e in run["events"]:
        if type(e) is Dropped:
            ship_of[e.robot] = e.ship
        elif type(e) is EdgeAdded:
            add(e.src), add(e.dst)
            a, b = find(e.src), find(e.dst)
            if a != b:
                if size[a] < size[b]:
                    a, b = b, a
                parent[b] = a
                size[a] += size[b]
        elif type(e) is Arrived:
            add(e.robot)
            engine_rule += size[find(e.robot)]
            paper_all += e.placed
            s = ship_of[e.robot]
            placed_of_ship[s] = placed_of_ship.get(s, 0) + 1
            paper_ship += placed_of_ship[s]
    pings = run["dep"].pings
    return {"engine": pings["broadcast"], "engine_rule": engine_rule, "paper": paper_all, "per_ship": paper_ship,
            "total": pings["total"], "placed": sum(r.status == "placed" for r in run["dep"].robots)}


def broadcasts(seeds: int) -> tuple[str, dict]:
    from uwcover.pipeline import deploy, load

    body, probes = [], {}
    for name in SCENES:
        base = load(scene_file(name))
        runs = [probe_run(base.with_(seed=base.seed + k)) for k in range(seeds)]
        check = deploy(base, verify=False, repair=False).deployment  # the watched run is the pipeline's
        assert (check.pings, check.mission_time_s) == (runs[0]["dep"].pings, runs[0]["dep"].mission_time_s)
        probes[name] = runs
        c = [broadcast_counts(r) for r in runs]
        assert all(x["engine"] == x["engine_rule"] for x in c), "the recomputed engine rule must match"
        get = lambda k: np.array([x[k] for x in c], dtype=float)  # noqa: E731
        eng, paper, ship, total = get("engine"), get("paper"), get("per_ship"), get("total")
        body.append([name, seeds, float(np.median(get("placed"))), float(np.median(eng)), float(np.median(paper)),
                     float(np.median(paper - eng)), float(np.median(ship)), float(np.median(total)),
                     float(np.median(total - eng + paper)), f"{np.median((paper - eng) / total):.1%}"])
    cmd = f"PYTHONPATH=. python bench/fidelity.py --seeds {seeds}"
    text = "\n".join([
        "### Broadcast pings: component size against |V(I^s)|", "",
        f"Command: `{cmd}` (section 4). The scene files as they are, seeds scene.seed + 0..{seeds - 1}, "
        "engine alone. Engine: `component_size` of the arriving robot (recomputed from the events: "
        "equal in every run). Paper: |V(I^s)| = robots deployed so far (\"increases from 1 to sum N^s\"). "
        "Per ship: robots of the arriving robot's ship so far. Totals are all pings (neighbour, "
        "broadcast, report).", "",
        md(["scene", "seeds", "robots placed: median", "broadcast, engine: median", "broadcast, paper: median",
            "paper - engine: median", "per-ship reading: median", "total pings, engine: median",
            "total pings, paper's count: median", "difference / total: median"], body)])
    return text, probes


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--estimate-seeds", type=int, default=200, help="seeds per policy for section 1")
    ap.add_argument("--seeds", type=int, default=50, help="seeds per scene and setting for sections 2-4")
    ap.add_argument("--resamples", type=int, default=10_000, help="bootstrap resamples")
    args = ap.parse_args(argv)
    print(f"Command: `PYTHONPATH=. python bench/fidelity.py --estimate-seeds {args.estimate_seeds} "
          f"--seeds {args.seeds} --resamples {args.resamples}`")
    print()
    print(robots_needed(args.estimate_seeds, args.resamples), end="\n\n", flush=True)
    text, by = mission_times(args.seeds)
    print(text, end="\n\n", flush=True)
    text4, probes = broadcasts(args.seeds)
    print(line19(by, probes), end="\n\n")
    print(text4)
    return 0


if __name__ == "__main__":
    sys.exit(main())
