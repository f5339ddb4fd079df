"""``uwcover estimate`` on a local cluster: with the planned placement (its plan already in
the disk cache) against ``--no-plan``, both as the command runs them (``python -m uwcover
estimate paper-open --seeds N --workers W``), in one run.

First one run with a cold cache (a cache folder of this run alone) makes the plan on a
worker beside the seeds; then the warm runs and the ``--no-plan`` runs take turns. Prints
each time, the medians and their ratio (target: warm within 1.3x of ``--no-plan``), and
checks that every run gives the same counts and the warm runs the cold run's plan.

    python bench/estimate.py [--seeds 100] [--workers 2] [--repeats 3]
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def estimate(seeds: int, workers: int, cache: Path, out: Path, *flags: str) -> tuple[float, dict]:
    """Wall time [s] of one ``uwcover estimate`` and its JSON."""
    cmd = [sys.executable, "-m", "uwcover", "estimate", "paper-open", "--seeds", str(seeds),
           "--workers", str(workers), "--json", str(out), *flags]
    env = {**os.environ, "UWCOVER_CACHE": str(cache)}
    env.pop("UWCOVER_SCHEDULER", None)   # --workers decides: a local cluster
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True)
    took = time.perf_counter() - t0
    if proc.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} exited {proc.returncode}:\n{proc.stderr}")
    return took, json.loads(out.read_text())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=100)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        cache, out = Path(tmp) / "cache", Path(tmp) / "e.json"
        cold, first = estimate(args.seeds, args.workers, cache, out)
        plan = first["obstacles_removed"]["planned"]
        print(f"cold cache (plan made on a worker): {cold:7.2f} s, plan {plan['robots']} robots, "
              f"{plan['method']}, verifier {plan['verdict']}")
        warm, bare = [], []
        for k in range(args.repeats):
            t, doc = estimate(args.seeds, args.workers, cache, out)
            assert doc["obstacles_removed"]["planned"] == plan, "the warm plan is not the cold one"
            assert doc["policies"] == first["policies"], "the seeds' counts changed"
            warm.append(t)
            t, doc = estimate(args.seeds, args.workers, cache, out, "--no-plan")
            assert doc["obstacles_removed"]["planned"] is None
            assert [p["robots_dropped"] for p in doc["policies"]] == [p["robots_dropped"] for p in first["policies"]]
            bare.append(t)
            print(f"repeat {k + 1}: warm plan cache {warm[-1]:7.2f} s, --no-plan {bare[-1]:7.2f} s")
    w, b = statistics.median(warm), statistics.median(bare)
    print(f"estimate paper-open --seeds {args.seeds} --workers {args.workers}, medians of {args.repeats}: "
          f"warm plan cache {w:.2f} s, --no-plan {b:.2f} s, ratio {w / b:.3f} (target <= 1.3); "
          f"cold cache {cold:.2f} s")


if __name__ == "__main__":
    main()
