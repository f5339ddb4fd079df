"""``uwcover site`` on a 400 m site of a 1521 x 1194 GeoTIFF: wall time and peak memory, cropped
to the site (the default) against reading the whole raster (``--whole``), each a fresh process.

The raster is synthetic unless ``--file`` names one: 1521 x 1194 pixels of 30 m in UTM zone 31N
(45.6 km x 35.8 km, tiled and deflated as a survey's GeoTIFF is), a seabed 8 to 42 m deep of
crossing ridges and channels. ``--run`` also deploys and verifies each written scene
(``uwcover run --no-record --no-plot``); the uncropped run takes minutes.

    python bench/site.py [--file FILE.tif --site LON LAT] [--run] [--whole]
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
WIDTH, HEIGHT, CELL = 1521, 1194, 30.0  # pixels, [m]
WEST, NORTH = 633820.0, 5931920.0       # [m] UTM 31N, the raster's north-west corner


def write_raster(path: Path) -> None:
    """The synthetic seabed as elevation [m] (negative down), float32, nodata NaN."""
    import rasterio
    from rasterio.transform import Affine

    x = (np.arange(WIDTH) + 0.5) * CELL
    y = (np.arange(HEIGHT) + 0.5) * CELL
    gx, gy = np.meshgrid(x, y)  # rows = y from the north edge
    depth = (25.0 + 9.0 * np.sin(gx / 700.0) * np.cos(gy / 1100.0)
             + 6.0 * np.sin((gx + 2.0 * gy) / 450.0) + 2.0 * np.cos(gx / 160.0))
    with rasterio.open(path, "w", driver="GTiff", width=WIDTH, height=HEIGHT, count=1,
                       dtype="float32", crs="EPSG:32631", nodata=float("nan"), tiled=True,
                       blockxsize=512, blockysize=512, compress="deflate",
                       transform=Affine(CELL, 0.0, WEST, 0.0, -CELL, NORTH)) as dst:
        dst.write((-depth).astype(np.float32), 1)


def centre_lonlat() -> tuple[float, float]:
    import pyproj

    tr = pyproj.Transformer.from_crs("EPSG:32631", "EPSG:4326", always_xy=True)
    lon, lat = tr.transform(WEST + WIDTH * CELL / 2, NORTH - HEIGHT * CELL / 2)
    return float(lon), float(lat)


def timed(cmd: list[str], keep: tuple[str, ...]) -> tuple[float, float, int, str]:
    """(wall [s], peak resident memory [MB], exit status, the output lines that start with one
    of ``keep``, joined) of ``cmd``, a fresh process."""
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True)
    text = proc.stdout.read()
    _, status, usage = os.wait4(proc.pid, 0)
    proc.returncode = os.waitstatus_to_exitcode(status)
    wall = time.perf_counter() - t0
    lines = [line.strip() for line in text.splitlines() if line.strip().startswith(keep)]
    return wall, usage.ru_maxrss / 1024, proc.returncode, "; ".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--file", type=Path, help="a GeoTIFF of elevations instead of the synthetic one")
    ap.add_argument("--site", nargs=2, type=float, metavar=("LON", "LAT"),
                    help="the site (default: the raster's centre)")
    ap.add_argument("--size", type=float, default=400.0)
    ap.add_argument("--whole", action="store_true", help="also the uncropped command (--whole)")
    ap.add_argument("--run", action="store_true", help="also run each written scene")
    args = ap.parse_args()
    uw = [sys.executable, "-m", "uwcover"]
    with tempfile.TemporaryDirectory() as tmp:
        tif = args.file
        if tif is None:
            tif = Path(tmp) / "synthetic.tif"
            write_raster(tif)
        import rasterio

        with rasterio.open(tif) as ds:
            shape = (ds.width, ds.height)
        site = args.site or (centre_lonlat() if args.file is None else None)
        where = ["--site", str(site[0]), str(site[1])] if site else []
        cases = {"cropped (default)": []}
        if args.whole:
            cases["whole raster (--whole)"] = ["--whole"]
        rows = []
        for name, extra in cases.items():
            scene = Path(tmp) / f"site{len(rows)}.toml"
            cmd = uw + ["site", str(tif.resolve()), "--values", "elevation", "--size", str(args.size),
                        *where, *extra, "--out", str(scene)]
            rows.append((f"uwcover site, {name}", *timed(cmd, ("uwcover site: fleet:", "uwcover: "))))
            if args.run:
                rows.append((f"uwcover run, {name}",
                             *timed(uw + ["run", str(scene), "--out", str(Path(tmp) / scene.stem),
                                          "--no-record", "--no-plot"], ("robots dropped", "run "))))
    print(f"raster: {args.file or 'synthetic'}, {shape[0]} x {shape[1]} pixels; site "
          f"{'the centre' if site is None else f'{site[0]:.5f} E {site[1]:.5f} N'}, {args.size:g} m")
    print(f"{'command':<34} {'wall_s':>7} {'peak_MB':>8} {'exit':>4}  what it said")
    for name, wall, rss, code, said in rows:
        print(f"{name:<34} {wall:>7.1f} {rss:>8.0f} {code:>4}  {said}")
    if args.whole:
        (_, w0, m0, *_), (_, w1, m1, *_) = rows[0], rows[2 if args.run else 1]
        print(f"cropped / whole: wall {w0 / w1:.2f}, peak memory {m0 / m1:.2f}")


if __name__ == "__main__":
    main()
