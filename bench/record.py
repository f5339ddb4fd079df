"""What recording costs: the engine alone against the engine streaming to an .rrd file.

Runs the paper scene (or the scene given as the first argument) in this one process, alternating
runs without and with the recorder, and prints medians, the overhead ratio and the file size.
The recorder's own share is split into setup (stream, blueprint, static scene), the events
during the run and close (flushing and finishing the file).

    python bench/record.py [SCENE.toml] [--runs N]
"""
from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

from uwcover.sim import engine
from uwcover.sinks.recording import Recorder
from uwcover.scene import load_scene

ROOT = Path(__file__).resolve().parent.parent


class _Timed:
    """Wraps a Recorder to time what its calls cost inside the run."""

    def __init__(self, rec: Recorder):
        self.rec, self.seconds = rec, 0.0

    def __call__(self, event) -> None:
        t0 = time.perf_counter()
        self.rec(event)
        self.seconds += time.perf_counter() - t0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scene", nargs="?", default=str(ROOT / "scenes" / "paper.toml"))
    ap.add_argument("--runs", type=int, default=7)
    args = ap.parse_args(argv)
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
