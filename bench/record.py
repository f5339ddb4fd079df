"""What recording costs: the engine alone against the engine streaming to an .rrd file.

Runs the paper scene (or the scene given as the first argument) in this one process, alternating
runs without and with the recorder, and prints medians, the overhead ratio and the file size.
The recorder's own share is split into setup (stream, blueprint, static scene), the events
during the run and close (flushing and finishing the file).

``--robots N`` instead drives the Recorder with a hand-made run of N robots (two ships filling
a lattice in a big open box, one at a time: drop, route, a step per dt, arrival, frontier,
two edges) and prints record time, file size and rows per entity kind, with the default
step decimation and without it (``max_steps=None``).

``--scale N`` runs the command line, ``uwcover run SCENE --no-verify --no-plot``, on the open
scene of ``bench/scale.py`` with N robots, in child processes, alternating ``--no-record``
and recorded runs; it prints the medians of wall time, peak memory (the child's maximum
resident set, from ``wait4``; this process stays small so that the child's figure is its own)
and CPU time of each, their ratios, and the size of the .rrd, against the targets. The
recorded child starts no process of its own (Rerun's encoder and the recording's drain are
threads of it), so its figures are the whole command's.

    python bench/record.py [SCENE.toml] [--runs N]
    python bench/record.py --robots 2000
    python bench/record.py --scale 2000 [--runs 3]
    python bench/record.py --replay 2000 [--runs 3]
    python bench/record.py --inline 2000 [--runs 3]
    python bench/record.py --memory 2000
    python bench/record.py --fixed [--runs 3]

``--replay N`` runs the engine once on that scene in this process, keeps its events, then
feeds them to a Recorder ``--runs`` times and prints the medians of what recording them
costs: main-thread CPU (``time.thread_time``: the engine's thread, what the run waits for),
all threads' CPU (``time.process_time``: with Rerun's encoder threads, which can use another
core) and wall time, including closing the file; and the chunks in the file.

``--inline N`` runs the engine on that scene in this process with a Recorder as its sink
(``--runs`` times) and prints the medians of the main-thread CPU spent inside the recorder's
calls (time.thread_time around each, less the same timer around a call that does nothing),
split into Step events and the rest, and in closing: what the run pays, each event coming
between two of the engine's steps (``--replay`` feeds the events of a finished run in a
tight loop).

``--memory N`` (Linux) records those events once and prints how far the resident set rose
above where it stood before the Recorder opened: at its highest during the run, and at its
highest including close (Rerun writes the file's footer, its chunk index, at close).
``--fixed`` prints, for child processes that import the engine and the command line alone or
also open and close a Recorder on a two-robot scene, the peak resident set and CPU time
(medians of --runs), and whether pandas got imported.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

# Only the standard library at the top: the --scale parent's memory is inherited by the
# figure of every child it starts (exec keeps the larger of the two high-water marks).

ROOT = Path(__file__).resolve().parent.parent
BENCH = Path(__file__).resolve().parent

TIME_TARGET, MEMORY_TARGET, SIZE_TARGET_MB = 1.3, 1.5, 30.0


class _Timed:
    """Wraps a Recorder to time what its calls cost inside the run."""

    def __init__(self, rec):
        self.rec, self.seconds = rec, 0.0

    def __call__(self, event) -> None:
        t0 = time.perf_counter()
        self.rec(event)
        self.seconds += time.perf_counter() - t0


SPACING = 20.0   # [m] lattice of the synthetic run
SPEED = 1.0      # [m/s]


def synthetic_run(n: int):
    """A scene and the events of an ``n``-robot run, in time order."""
    import numpy as np

    from uwcover import events as ev
    from uwcover.scene import parse_scene

    side = math.ceil(n ** (1 / 3))
    size = side * SPACING
    scene = parse_scene({
        "name": f"synthetic-{n}", "seed": 0, "dt": 1.0,
        "workspace": {"min": [0, 0, 0], "max": [size, size, size]},
        "ships": [{"name": "p1", "position": [0, 0, 0], "manifest": [{"r_dc": SPACING, "speed": SPEED}],
                   "robots": (n + 1) // 2},
                  {"name": "p2", "position": [size, size, 0], "manifest": [{"r_dc": SPACING, "speed": SPEED}],
                   "robots": n // 2}],
    })
    ships = [np.array(s.position, dtype=float) for s in scene.ships]
    g = (np.arange(side) + 0.5) * SPACING
    lattice = np.stack(np.meshgrid(g, g, g, indexing="ij"), axis=-1).reshape(-1, 3)
    rng = np.random.default_rng(0)
    events: list = []
    t, pings = 0.0, 0
    for r in range(n):
        ship = r % 2
        start, target = ships[ship], lattice[r]
        events.append(ev.Dropped(t, r, ship, r // 2 + 1, SPACING, SPEED, start.copy()))
        mid = np.array([target[0], target[1], start[2]])
        waypoints = np.array([start, mid, target])
        events.append(ev.TargetChosen(t, r, max(r - 2, 0), target.copy(), waypoints))
        pos = start.copy()
        for w in waypoints[1:]:
            while np.linalg.norm(w - pos) > SPEED:
                pos = pos + SPEED * (w - pos) / np.linalg.norm(w - pos)
                t += 1.0
                events.append(ev.Step(t, r, pos.copy()))
            pos = w.copy()
        t += 1.0
        events.append(ev.Step(t, r, pos.copy()))
        placed = pos + rng.normal(0, 0.5, 3)
        pings += 12
        events.append(ev.Arrived(t, r, placed, placed + rng.normal(0, 0.3, 3), 1, pings, r + 1, (r + 1) / n))
        if r:
            host = max(r - 2, 0)
            events += [ev.EdgeAdded(t, host, r, SPACING), ev.EdgeAdded(t, r, host, SPACING)]
            events.append(ev.FrontierChanged(t, host, np.zeros((0, 3))))
        events.append(ev.FrontierChanged(t, r, placed + SPACING * np.eye(3)))
    events.append(ev.Finished(t, "complete", 0))
    return scene, events


def synthetic(n: int) -> int:
    from uwcover import events as ev
    from uwcover.sinks.recording import MAX_STEPS, Recorder

    t0 = time.perf_counter()
    scene, events = synthetic_run(n)
    steps = sum(isinstance(e, ev.Step) for e in events)
    print(f"synthetic run          {n} robots, {len(events)} events, {steps} steps "
          f"(made in {time.perf_counter() - t0:.1f} s)")
    with tempfile.TemporaryDirectory() as tmp:
        for label, kw in ((f"max_steps={MAX_STEPS}", {}), ("max_steps=None", {"max_steps": None})):
            out = Path(tmp) / "big.rrd"
            t0 = time.perf_counter()
            with Recorder(scene, rrd=out, recording_id="bench-big", **kw) as rec:
                for e in events:
                    rec(e)
                t1 = time.perf_counter()
            t2 = time.perf_counter()
            print(f"{label:22s} record {t1 - t0:6.2f} s + close {t2 - t1:6.2f} s, "
                  f"rrd {out.stat().st_size / 1e6:8.1f} MB")
            _sizes(out)
    return 0


def _sizes(path: Path) -> None:
    """Rows and bytes (uncompressed Arrow) per entity kind."""
    import rerun as rr

    kinds: dict[str, list[int]] = {}
    for chunk in rr.chunk.RrdReader(path).stream():
        name = chunk.entity_path.lstrip("/")
        kind = "world/moving/*" if name.startswith("world/moving/") else name
        k = kinds.setdefault(kind, [0, 0, 0])
        k[0] += 1
        k[1] += chunk.num_rows
        k[2] += chunk.to_record_batch().nbytes
    for kind, (chunks, nrows, nbytes) in sorted(kinds.items(), key=lambda kv: -kv[1][2])[:8]:
        print(f"    {kind:34s} {chunks:6d} chunks {nrows:8d} rows {nbytes / 1e6:8.1f} MB")


RUNS, SCALE_RUNS = 7, 3


def _toml(value) -> str:
    """A TOML value: tables inline (the scale scene is numbers, strings, lists and tables)."""
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k} = {_toml(v)}" for k, v in value.items()) + "}"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        return repr(value)
    return json.dumps(str(value))


def write_scale_scene(robots: int, path: Path) -> None:
    """``bench/scale.py``'s open scene of ``robots`` robots, as a scene file."""
    sys.path.insert(0, str(BENCH))
    import scale

    docs = []
    real = scale.parse_scene
    scale.parse_scene = lambda doc: docs.append(doc) or real(doc)  # the document it parses
    try:
        scale.scale_scene(robots)
    finally:
        scale.parse_scene = real
    path.write_text("".join(f"{k} = {_toml(v)}\n" for k, v in docs[0].items()))


def _child(cmd: list[str]) -> tuple[float, float, float]:
    """Wall time [s], peak resident memory [MB] and CPU time (user + system, all threads)
    [s] of the child process ``cmd``."""
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t0
    proc.returncode = os.waitstatus_to_exitcode(status)
    err = proc.stderr.read().decode(errors="replace")
    proc.stderr.close()
    if proc.returncode:
        raise SystemExit(f"{' '.join(cmd)} exited {proc.returncode}:\n{err}")
    return wall, usage.ru_maxrss / 1024, usage.ru_utime + usage.ru_stime  # ru_maxrss: KiB on Linux


def command_line(robots: int, runs: int) -> int:
    """``uwcover run --no-verify --no-plot`` on the scale scene, with and without --no-record."""
    med = statistics.median
    with tempfile.TemporaryDirectory() as tmp:
        scene = Path(tmp) / f"scale-{robots}.toml"
        subprocess.run([sys.executable, __file__, "--write-scale", str(robots), str(scene)], check=True)
        run = [sys.executable, "-m", "uwcover", "run", str(scene), "-q", "--no-verify", "--no-plot"]
        bare, recorded, sizes = [], [], []
        for k in range(runs):
            bare.append(_child(run + ["--out", str(Path(tmp) / f"bare{k}"), "--no-record"]))
            out = Path(tmp) / f"rec{k}"
            recorded.append(_child(run + ["--out", str(out)]))
            sizes.append((out / "recording.rrd").stat().st_size / 1e6)
            print(f"  run {k + 1}: --no-record {bare[-1][0]:6.2f} s {bare[-1][1]:7.0f} MB {bare[-1][2]:6.2f} s CPU;"
                  f"  recorded {recorded[-1][0]:6.2f} s {recorded[-1][1]:7.0f} MB {recorded[-1][2]:6.2f} s CPU, "
                  f"rrd {sizes[-1]:6.1f} MB", flush=True)
    tb, mb, cb = (med(x[i] for x in bare) for i in range(3))
    tr, mr, cr = (med(x[i] for x in recorded) for i in range(3))
    print(f"scene                  scale-{robots} (bench/scale.py), uwcover run --no-verify --no-plot, "
          f"{runs} runs each, medians")
    print(f"--no-record            {tb:8.2f} s {mb:8.0f} MB peak {cb:8.2f} s CPU")
    print(f"recorded               {tr:8.2f} s {mr:8.0f} MB peak {cr:8.2f} s CPU")
    print(f"time ratio             {tr / tb:8.2f}   (target <= {TIME_TARGET}; wall clock)")
    print(f"CPU time ratio         {cr / cb:8.2f}   (user + system, all threads: less sensitive to a "
          "loaded machine)")
    print(f"peak memory ratio      {mr / mb:8.2f}   (target <= {MEMORY_TARGET})")
    print(f"rrd size               {med(sizes):8.1f} MB (target <= {SIZE_TARGET_MB:g} MB)")
    return 0


def replay(robots: int, runs: int) -> int:
    """Record the events of one engine run on the scale scene ``runs`` times."""
    import rerun as rr

    from uwcover.sinks.recording import Recorder

    med = statistics.median
    with tempfile.TemporaryDirectory() as tmp:
        scene, events = _scale_events(robots, Path(tmp))
        main_cpu, all_cpu, wall = [], [], []
        for k in range(runs):
            out = Path(tmp) / f"replay{k}.rrd"
            c0, p0, w0 = time.thread_time(), time.process_time(), time.perf_counter()
            with Recorder(scene, rrd=out, recording_id=f"replay-{k}") as rec:
                for e in events:
                    rec(e)
            main_cpu.append(time.thread_time() - c0)
            all_cpu.append(time.process_time() - p0)
            wall.append(time.perf_counter() - w0)
        chunks = sum(1 for _ in rr.chunk.RrdReader(out).stream())
        size = out.stat().st_size / 1e6
    print(f"replay                 scale-{robots}: {len(events)} events, {runs} recordings, medians")
    print(f"main-thread CPU        {med(main_cpu):8.2f} s")
    print(f"all threads' CPU       {med(all_cpu):8.2f} s")
    print(f"wall                   {med(wall):8.2f} s")
    print(f"chunks                 {chunks:8d}   rrd {size:.1f} MB")
    return 0


def inline(robots: int, runs: int) -> int:
    """The recorder's main-thread CPU inside one engine run on the scale scene, ``runs`` times."""
    from uwcover import events as ev
    from uwcover.scene import load_scene
    from uwcover.sim import engine
    from uwcover.sinks.recording import Recorder

    med = statistics.median
    tt, step = time.thread_time, ev.Step
    got: list[tuple[float, float, float, float]] = []
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / f"scale-{robots}.toml"
        write_scale_scene(robots, path)
        scene = load_scene(path)
        for k in range(runs):
            acc = {"steps": 0.0, "other": 0.0, "timer": 0.0}
            rec = Recorder(scene, rrd=Path(tmp) / f"inline{k}.rrd", recording_id=f"inline-{k}")

            def sink(e, rec=rec, acc=acc):
                t0 = tt()
                rec(e)
                t1 = tt()
                t2 = tt()  # an empty interval: what the timer itself adds to each call's
                acc["steps" if type(e) is step else "other"] += t1 - t0
                acc["timer"] += t2 - t1

            engine.run(scene, on_event=sink)
            t0 = tt()
            rec.close()
            got.append((acc["steps"], acc["other"], acc["timer"], tt() - t0))
    steps, other, timer, close = (med(g[i] for g in got) for i in range(4))
    print(f"inline                 scale-{robots}: the recorder inside the engine's run, {runs} runs, medians")
    print(f"main-thread CPU        {steps + other - timer:8.2f} s in its calls ({steps:.2f} s Step events, "
          f"{other:.2f} s the rest, less {timer:.2f} s of timer); {close:.2f} s closing")
    return 0


def _scale_events(robots: int, folder: Path) -> tuple:
    """The scale scene of ``robots`` (written to ``folder``) and one engine run's events."""
    from uwcover.scene import load_scene
    from uwcover.sim import engine

    path = folder / f"scale-{robots}.toml"
    write_scale_scene(robots, path)
    scene = load_scene(path)
    events: list = []
    engine.run(scene, on_event=events.append)
    return scene, events


def _status_mb(key: str) -> float:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith(key):
                return int(line.split()[1]) / 1024
    raise KeyError(key)


def memory(robots: int) -> int:
    """The resident set the Recorder adds on one engine run's events (Linux's VmHWM, reset
    before it opens)."""
    from uwcover.sinks.recording import Recorder

    with tempfile.TemporaryDirectory() as tmp:
        scene, events = _scale_events(robots, Path(tmp))
        out = Path(tmp) / "memory.rrd"
        with open("/proc/self/clear_refs", "w") as f:
            f.write("5")  # resets the peak (VmHWM) to the current resident set
        before = _status_mb("VmRSS:")
        with Recorder(scene, rrd=out, recording_id="memory") as rec:
            for e in events:
                rec(e)
            run_peak = _status_mb("VmHWM:")
        close_peak = _status_mb("VmHWM:")
        size = out.stat().st_size / 1e6
    print(f"memory                 scale-{robots}: resident {before:.0f} MB before the Recorder opened")
    print(f"  highest in the run   +{run_peak - before:6.0f} MB")
    print(f"  highest with close   +{close_peak - before:6.0f} MB   (rrd {size:.1f} MB)")
    return 0


FIXED_CHILD = """
import sys, resource, time
from pathlib import Path
import uwcover.sim.engine, uwcover.cli
from uwcover.scene import parse_scene
scene = parse_scene({"name": "fixed", "seed": 0, "workspace": {"min": [0, 0, 0], "max": [100, 100, 100]},
                     "ships": [{"name": "p1", "position": [50, 50, 0], "robots": 2}]})
if sys.argv[1] == "recorder":
    from uwcover.sinks.recording import Recorder
    with Recorder(scene, rrd=Path(sys.argv[2]), recording_id="fixed"):
        pass
print("pandas" in sys.modules)
"""


def fixed(runs: int) -> int:
    """What importing Rerun and opening a recording cost, whatever the run."""
    med = statistics.median
    with tempfile.TemporaryDirectory() as tmp:
        out = {}
        for kind in ("engine", "recorder"):
            got = []
            for _ in range(runs):
                cmd = [sys.executable, "-c", FIXED_CHILD, kind, str(Path(tmp) / "fixed.rrd")]
                t0 = time.perf_counter()
                proc = subprocess.Popen(cmd, stdout=subprocess.PIPE)
                _, status, usage = os.wait4(proc.pid, 0)
                pandas = proc.stdout.read().decode().strip()
                proc.stdout.close()
                if os.waitstatus_to_exitcode(status):
                    raise SystemExit(f"{kind} child failed")
                got.append((usage.ru_maxrss / 1024, usage.ru_utime + usage.ru_stime, time.perf_counter() - t0))
            out[kind] = got
            print(f"{kind:22s} {med(g[0] for g in got):8.0f} MB peak {med(g[1] for g in got):6.2f} s CPU "
                  f"{med(g[2] for g in got):6.2f} s wall; pandas imported: {pandas}")
    mb = med(g[0] for g in out["recorder"]) - med(g[0] for g in out["engine"])
    cpu = med(g[1] for g in out["recorder"]) - med(g[1] for g in out["engine"])
    print(f"fixed cost             {mb:8.0f} MB      {cpu:6.2f} s CPU")
    return 0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scene", nargs="?", default=str(ROOT / "scenes" / "paper.toml"))
    ap.add_argument("--runs", type=int, default=RUNS, help=f"runs of each kind (default {RUNS}; "
                    f"{SCALE_RUNS} with --scale)")
    ap.add_argument("--robots", type=int, help="a synthetic run of this many robots instead")
    ap.add_argument("--scale", type=int, metavar="N",
                    help="the command line on bench/scale.py's open scene of N robots instead")
    ap.add_argument("--replay", type=int, metavar="N",
                    help="record one engine run's events on the scale scene of N robots, --runs times")
    ap.add_argument("--inline", type=int, metavar="N",
                    help="the recorder's main-thread CPU inside an engine run on the scale scene of N robots")
    ap.add_argument("--memory", type=int, metavar="N",
                    help="the resident set a Recorder adds on the scale scene of N robots (Linux)")
    ap.add_argument("--fixed", action="store_true", help="what importing Rerun and opening a recording cost")
    ap.add_argument("--write-scale", nargs=2, metavar=("N", "FILE"), help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.write_scale:
        write_scale_scene(int(args.write_scale[0]), Path(args.write_scale[1]))
        return 0
    if args.memory:
        return memory(args.memory)
    if args.fixed:
        return fixed(args.runs if args.runs != RUNS else SCALE_RUNS)
    if args.inline:
        return inline(args.inline, args.runs if args.runs != RUNS else SCALE_RUNS)
    if args.replay:
        return replay(args.replay, args.runs if args.runs != RUNS else SCALE_RUNS)
    if args.scale:
        return command_line(args.scale, args.runs if args.runs != RUNS else SCALE_RUNS)
    if args.robots:
        return synthetic(args.robots)
    from uwcover.scene import load_scene
    from uwcover.sim import engine
    from uwcover.sinks.recording import Recorder

    scene = load_scene(args.scene)
    engine.run(scene)  # warm-up: imports, Open3D, caches

    bare, recorded, setup, during, close = [], [], [], [], []
    size = 0
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(args.runs):
            t0 = time.perf_counter()
            engine.run(scene)
            bare.append(time.perf_counter() - t0)

            out = Path(tmp) / f"run{k}.rrd"
            t0 = time.perf_counter()
            rec = Recorder(scene, rrd=out, recording_id=f"bench-{k}")
            t1 = time.perf_counter()
            timed = _Timed(rec)
            engine.run(scene, on_event=timed)
            t2 = time.perf_counter()
            rec.close()
            t3 = time.perf_counter()
            recorded.append(t3 - t0)
            setup.append(t1 - t0)
            during.append(timed.seconds)
            close.append(t3 - t2)
            size = out.stat().st_size

    med = statistics.median
    e, r = med(bare), med(recorded)
    print(f"scene                  {scene.name} ({args.scene}), {args.runs} runs each, medians")
    print(f"engine alone           {e * 1e3:8.1f} ms")
    print(f"engine + recording     {r * 1e3:8.1f} ms")
    print(f"overhead ratio         {r / e:8.3f}   (target <= 1.25)")
    print(f"  recorder setup       {med(setup) * 1e3:8.1f} ms")
    print(f"  recorder in the run  {med(during) * 1e3:8.1f} ms")
    print(f"  recorder close       {med(close) * 1e3:8.1f} ms")
    print(f"rrd size               {size / 1e6:8.2f} MB   (target < 20 MB)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
