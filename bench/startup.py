"""Process wall time of short commands against importing Open3D alone, measured side by side.

Each command runs as a fresh ``python`` process, the commands interleaved round by round so
machine load hits them alike; the script prints medians and the ratio to the Open3D import
(through ``uwcover.geometry._open3d``, which also loads libusb where the system has none).

    python bench/startup.py [--repeats N]
"""
from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def commands(out: str) -> dict[str, list[str]]:
    py = [sys.executable]
    return {
        "import open3d (baseline)": py + ["-c", "from uwcover.geometry._open3d import load; load()"],
        "python -c pass": py + ["-c", "pass"],
        "import uwcover.sim.engine": py + ["-c", "import uwcover.sim.engine"],
        "import verify": py + ["-c", "import verify"],
        "uwcover --help": py + ["-m", "uwcover", "--help"],
        "uwcover run paper-open (no verify/record/plot)":
            py + ["-m", "uwcover", "run", "scenes/paper-open.toml", "--no-verify", "--no-record",
                  "--no-plot", "--out", out],
        "uwcover run paper (no verify/record/plot)":
            py + ["-m", "uwcover", "run", "scenes/paper.toml", "--no-verify", "--no-record",
                  "--no-plot", "--out", out],
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as out:
        cmds = commands(out)
        times: dict[str, list[float]] = {name: [] for name in cmds}
        for _ in range(args.repeats):
            for name, cmd in cmds.items():
                t0 = time.perf_counter()
                subprocess.run(cmd, cwd=ROOT, check=True, stdout=subprocess.DEVNULL)
                times[name].append(time.perf_counter() - t0)
    base = statistics.median(times["import open3d (baseline)"])
    print(f"{'command':<48} {'median_s':>8} {'x open3d':>8}")
    for name, ts in times.items():
        m = statistics.median(ts)
        print(f"{name:<48} {m:>8.2f} {m / base:>7.2f}x")
    print(f"medians of {args.repeats} fresh processes each, interleaved")


if __name__ == "__main__":
    main()
