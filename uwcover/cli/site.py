"""``uwcover site FILE``: a scene for a site on a seabed grid file (GeoTIFF, netCDF, XYZ): a
square workspace centred on the site, read through a crop around it, and a fleet sized from
the planned placement and the volume bounds (:mod:`uwcover.analysis.fleet`)."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from uwcover.errors import InputError, echo, path_arg, progress_bar
from uwcover.scene.model import CROP_FRAMES, GRID_PROJECTIONS, GRID_VALUES


def add_parser(sub) -> None:
    p = sub.add_parser("site", help="write a scene for a site on a seabed grid file",
                       description="Read a seabed grid file (GeoTIFF, netCDF, XYZ) as a scene "
                       "would, place a square workspace on it, size the fleet and write the "
                       "scene. Only the window around the site is read.")
    p.add_argument("file", type=path_arg, help="the grid file")
    p.add_argument("--site", nargs=2, type=float, metavar=("LON", "LAT"),
                   help="centre of the workspace [degrees] (default: the grid's centre)")
    p.add_argument("--size", type=float, default=400.0, help="workspace side [m] (default 400)")
    p.add_argument("--out", default="-", metavar="SCENE.toml",
                   help="write the scene here ('-': stdout, the default)")
    p.add_argument("--force", action="store_true", help="replace an existing --out file")
    p.add_argument("--name", help="the scene's name (default: the --out file's stem)")
    p.add_argument("--robots", type=int, metavar="N",
                   help="carry N robots (default: 2 x the planned placement, at least 2 x the "
                   "BCC covering bound)")
    p.add_argument("--values", choices=GRID_VALUES, help="the file holds elevation (negative "
                   "down, as GEBCO) or depth (positive down); netCDF metadata may say")
    p.add_argument("--variable", help="netCDF: the data variable")
    crop = p.add_mutually_exclusive_group()
    crop.add_argument("--crop", nargs=4, type=float, metavar=("X0", "Y0", "X1", "Y1"),
                      help="read this box instead of the site's (lon/lat degrees unless "
                      "--crop-crs file)")
    crop.add_argument("--whole", action="store_true",
                      help="read the whole grid into the scene (slow on a large file)")
    p.add_argument("--crop-crs", choices=CROP_FRAMES, default="lonlat")
    p.add_argument("--projection", choices=GRID_PROJECTIONS, default="utm",
                   help="for lon/lat grids: UTM zone of the centre, or a local tangent plane")
    p.add_argument("--resample", type=float, metavar="CELL", help="new cell [m]")
    p.add_argument("--crs", help="XYZ files: the CRS of x, y (EPSG:4326 for lon/lat)")
    p.set_defaults(func=_site)


def _site(args: argparse.Namespace) -> int:
    import tomllib

    from uwcover.analysis.estimate import SUPPLY_PER_SHIP
    from uwcover.analysis.fleet import size_fleet
    from uwcover.files import STDOUT, check_target, refuse_inputs
    from uwcover.scene import parse_scene
    from uwcover.scene.model import GridCrop
    from uwcover.sites.writer import locate, scene_text, write_scene

    def say(text: str) -> None:
        echo(f"uwcover site: {text}", file=sys.stderr, flush=True)

    out = args.out
    if not out.strip():
        raise InputError("--out ''", "", "is empty; give a file name, or - for stdout")
    if args.robots is not None and args.robots < 1:
        raise InputError("--robots", "", f"must be >= 1, got {args.robots}")
    if out != STDOUT:
        check_target(out, "--out")
        refuse_inputs(out, [args.file], "--out")
        if Path(out).exists() and not args.force:
            raise InputError(f"--out {out}", "", "exists; pass --force to replace it")
    crop = None
    if args.crop is not None:
        x0, y0, x1, y1 = args.crop
        crop = GridCrop(min=(x0, y0), max=(x1, y1), crs=args.crop_crs)
    scene_dir = Path(out).parent if out != STDOUT else Path(".")
    name = args.name or (Path(out).stem if out != STDOUT else args.file.stem) or "site"
    say(f"reading {args.file} ({'the whole grid' if args.whole else 'the window around the site'})")
    site = locate(args.file, site=tuple(args.site) if args.site else None, size=args.size,
                  values=args.values, variable=args.variable, crop=crop, whole=args.whole,
                  resample=args.resample, projection=args.projection, crs=args.crs)
    g = site.grid
    nx, ny = g.depth.shape
    say(f"read {site.window()}: a grid of {nx} x {ny} nodes, cell {g.cell[0]:.4g} x "
        f"{g.cell[1]:.4g} m; seabed "
        f"{site.seabed[0]:.1f} to {site.seabed[1]:.1f} m deep in the {args.size:g} m box, "
        f"{site.under_ship:.1f} m under the ship")
    # The scene with a full supply, so that the manifest's cycle is all there to size from.
    text = scene_text(site, name=name, robots=SUPPLY_PER_SHIP, scene_dir=scene_dir)
    scene = parse_scene(tomllib.loads(text), path=scene_dir / f"{name}.toml")
    if args.robots is None:
        say("sizing the fleet: planning a placement with the whole map known")
    stage = [""]

    def planning(text: str) -> None:  # one line per planner setting, not per round
        head = text.split(":")[0]
        if head != stage[0]:
            stage[0] = head
            say(text)

    try:
        with progress_bar("plan") as bar:  # on a terminal; else one line per planner setting
            fleet = size_fleet(scene, robots=args.robots, progress=bar.text if bar.on else planning)
    except ValueError as err:  # no free water in the box
        raise InputError(args.file, "site", str(err)) from None
    say(fleet.line)
    text = scene_text(site, name=name, robots=fleet.robots, fleet=fleet.line, scene_dir=scene_dir)
    write_scene(out, text, force=args.force, inputs=(args.file,))
    if out != STDOUT:
        say(f"wrote {out}: run it with `uwcover run {out}`")
    return 0
