"""``python -m verify DEPLOYMENT.json|ROBOTS.csv [...]``: prove or refute a deployment.

Exit status: 0 every enforced check passed, 1 a check failed, 2 bad input (one line on
stderr naming the file, the key and the problem; argparse's own errors also give 2). The
readable summary goes to stdout; progress lines go to stderr, only when stderr is a terminal
and ``--quiet`` is not given, so pipes and CI logs stay clean.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

from uwcover.errors import InputError
from uwcover.scene import load_scene

EXIT_OK, EXIT_FAILED, EXIT_INPUT = 0, 1, 2
# --max-memory: the slab's working arrays take about this many bytes a voxel (verify.blocks),
# and the process itself (Python, numpy, Open3D, the scene) about MIN_MEMORY before any.
BYTES_PER_BLOCK_VOXEL = 24
MIN_MEMORY = 512 * 2 ** 20


def _positive(text: str) -> float:
    value = _number(text)
    if not value > 0:
        raise argparse.ArgumentTypeError(f"must be > 0, got {text}")
    return value


def _nonnegative(text: str) -> float:
    value = _number(text)
    if not value >= 0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {text}")
    return value


def _block_voxels(text: str) -> int:
    try:
        value = int(text.replace("_", ""))
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a whole number: {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {text}")
    return value


def _max_memory(text: str) -> int:
    """``2G``, ``512M``, ``1.5G`` or plain bytes -> bytes."""
    t = text.strip().upper().removesuffix("B")
    scale = {"K": 2 ** 10, "M": 2 ** 20, "G": 2 ** 30}.get(t[-1:], 1)
    try:
        value = float(t[:-1] if scale > 1 else t) * scale
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a size: {text!r} (say 2G or 512M)") from None
    if not (math.isfinite(value) and value >= MIN_MEMORY):
        raise argparse.ArgumentTypeError(f"must be at least {MIN_MEMORY // 2 ** 20} MB, got {text}")
    return int(value)


def _number(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be finite, got {text}")
    return value


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="verify", description="Independently verify an underwater sensor-network deployment: "
        "geometric and line-of-sight coverage, reachable free space, connectivity, localization, "
        "safe paths. Exit 0 all pass, 1 a check failed, 2 bad input.")
    p.add_argument("deployment", type=Path, help="deployment.json (uwcover.deployment/1) or a CSV of x,y,z,r_dc")
    p.add_argument("--scene", type=Path, help="scene TOML (required for a CSV; overrides the one the JSON names)")
    p.add_argument("--resolution", type=_positive, default=1.0, metavar="H", help="voxel edge [m] (default 1)")
    p.add_argument("--certify", type=_positive, default=None, metavar="EPS",
                   help="also certify coverage with an octree down to cells of EPS m")
    p.add_argument("--los", action=argparse.BooleanOptionalAction, default=True,
                   help="line-of-sight coverage check (default on)")
    p.add_argument("--hole-tolerance", type=_nonnegative, default=0.0, metavar="M3",
                   help="reachable holes up to this volume [m^3] pass (default 0)")
    p.add_argument("--max-loc-error", type=_nonnegative, default=10.0, metavar="M",
                   help="largest allowed |estimate - position| [m] (default 10)")
    size = p.add_mutually_exclusive_group()
    size.add_argument("--block-voxels", type=_block_voxels, default=None, metavar="N",
                      help="voxel checks in slabs of at most N voxels (whole x layers): bounds "
                      "memory, same verdict (default 16,777,216)")
    size.add_argument("--max-memory", type=_max_memory, default=None, metavar="SIZE",
                      help="choose the slab size so the run stays under about SIZE (say 4G); "
                      "same verdict")
    p.add_argument("--require-uplink", action="store_true",
                   help="fail when a robot has no directed route back to a first robot")
    p.add_argument("--json", type=Path, metavar="FILE", help="write the verdict as JSON")
    p.add_argument("--rrd", type=Path, metavar="FILE", help="write a Rerun recording of the verdict")
    p.add_argument("--force", action="store_true", help="verify even when the scene file changed since the run")
    p.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    return p


def load_inputs(args: argparse.Namespace):
    """The deployment and its scene, checked against each other. Raises :class:`InputError`."""
    from uwcover import deployment as dio

    path: Path = args.deployment
    if path.suffix.lower() == ".csv":
        if args.scene is None:
            raise InputError(path, "--scene", "a robots CSV names no scene: give --scene SCENE.toml")
        dep = dio.read_robots_csv(path)
    else:
        dep = dio.read(path)
    scene_path = args.scene or (Path(dep.scene) if dep.scene else None)
    if scene_path is None:
        raise InputError(path, "scene", "the deployment names no scene: give --scene SCENE.toml")
    scene = load_scene(scene_path)
    mismatch = dep.scene_sha256 is not None and dep.scene_sha256 != scene.sha256
    if mismatch and not args.force:
        raise InputError(path, "scene_sha256", f"{dep.scene_sha256[:12]}... does not match {scene_path} "
                         f"({scene.sha256[:12]}...): the scene changed since the run; --force verifies anyway")
    return dep, scene, mismatch


def main(argv: list[str] | None = None) -> int:
    try:
        args = parser().parse_args(argv)
    except SystemExit as exit_:  # argparse: --help (0) or a usage error (2)
        return int(exit_.code or 0) if not isinstance(exit_.code, str) else EXIT_INPUT
    try:
        dep, scene, mismatch = load_inputs(args)
    except InputError as err:
        print(f"verify: {err}", file=sys.stderr)
        return EXIT_INPUT
    if mismatch:
        print(f"verify: warning: {args.deployment}: scene_sha256 does not match the scene file; "
              "verifying anyway (--force)", file=sys.stderr)

    from verify.blocks import DEFAULT_BLOCK_VOXELS
    from verify.check import check
    from verify.grid import make_grid

    try:
        make_grid(scene.workspace.min, scene.workspace.max, args.resolution)
    except ValueError as err:
        print(f"verify: --resolution: {err}", file=sys.stderr)
        return EXIT_INPUT
    block_voxels = args.block_voxels or DEFAULT_BLOCK_VOXELS
    if args.max_memory is not None:
        block_voxels = max(1, (args.max_memory - MIN_MEMORY) // BYTES_PER_BLOCK_VOXEL)
    show = not args.quiet and sys.stderr.isatty()
    last: list = [None]

    def progress(stage: str, fraction: float) -> None:
        # One line per stage and tenth: a few dozen lines for a whole run.
        key = (stage, int(fraction * 10))
        if key != last[0]:
            last[0] = key
            print(f"verify: {stage} {key[1] * 10:3d} %", file=sys.stderr, flush=True)

    t0 = time.perf_counter()
    try:
        verdict = check(dep, scene, resolution=args.resolution, los=args.los, certify_eps=args.certify,
                        hole_tolerance=args.hole_tolerance, max_loc_error=args.max_loc_error,
                        progress=progress if show else None, require_uplink=args.require_uplink,
                        block_voxels=block_voxels)
    except ValueError as err:
        if not str(err).startswith("certify:"):
            raise
        print(f"verify: --certify: {err}", file=sys.stderr)
        return EXIT_INPUT
    elapsed = time.perf_counter() - t0
    data = verdict.to_json()
    data["inputs"]["deployment"] = str(args.deployment)
    data["inputs"]["forced_scene_mismatch"] = bool(mismatch)
    print(verdict.summary())
    print(f"verified in {elapsed:.2f} s" + (f" in {verdict.blocks} slabs" if verdict.blocks > 1 else ""))
    try:
        if args.json is not None:
            from uwcover.files import write_text_atomic

            args.json.parent.mkdir(parents=True, exist_ok=True)
            write_text_atomic(args.json, json.dumps(data, indent=1, allow_nan=False) + "\n")
            print(f"wrote {args.json}")
        if args.rrd is not None:
            from verify.record import write_recording

            write_recording(args.rrd, verdict, scene)
            print(f"wrote {args.rrd}")
    except OSError as err:
        print(f"verify: cannot write output: {err}", file=sys.stderr)
        return EXIT_INPUT
    return EXIT_OK if verdict.passed else EXIT_FAILED
