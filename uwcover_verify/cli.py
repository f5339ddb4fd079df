"""``python -m verify DEPLOYMENT.json|ROBOTS.csv [...]``: prove or refute a deployment.

Exit status: 0 every enforced check passed, 1 a check failed, 2 bad input or an output that
cannot be written (one line on stderr naming the file, the key and the problem; usage errors
also give 2, in one line), 3 an internal error (one line; the traceback saved to a file), 130
interrupted (Ctrl-C), 143 terminated (SIGTERM), 141 stdout closed by its reader. The
readable summary goes to stdout; a progress bar goes to stderr, only when stderr is a
terminal; ``-q`` prints nothing but errors (a JSON sent to ``--json -`` still goes to stdout),
``-v`` adds log lines.
"""
from __future__ import annotations

import argparse
import json
import logging
import math
import sys
import time
from pathlib import Path

from uwcover.errors import InputError
from uwcover.scene import load_scene

from uwcover_verify.resolution import COARSE_FRACTION, check_resolution  # noqa: F401 (the one rule)

EXIT_OK, EXIT_FAILED, EXIT_INPUT, EXIT_INTERNAL, EXIT_INTERRUPTED = 0, 1, 2, 3, 130
log = logging.getLogger(__name__)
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


def _workers(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a whole number: {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {text}")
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


def add_cluster_flags(p: argparse.ArgumentParser) -> None:
    """``--workers N`` | ``--scheduler ADDR``: where the verifier's slabs run (read by
    :func:`on_cluster`)."""
    where = p.add_mutually_exclusive_group()
    where.add_argument("--workers", type=_workers, default=None, metavar="N",
                       help="verify the slabs on a local Dask cluster of N single-threaded worker "
                       "processes (0: this process, the default); same verdict; needs the study extra")
    where.add_argument("--scheduler", metavar="ADDR",
                       help="verify the slabs on the workers of a running Dask scheduler, "
                       "tcp://HOST:PORT; same verdict")


def parser(prog: str = "verify", *, add_help: bool = True) -> argparse.ArgumentParser:
    """The verifier's flags (``add_help=False``: as a parent of ``uwcover verify``'s entry in
    ``uwcover``'s parser, for its shell completion)."""
    from uwcover._version import __version__

    from uwcover.errors import OneLineParser, add_output_flags, path_arg

    p = OneLineParser(
        prog=prog, description="Independently verify an underwater sensor-network deployment: "
        "geometric and line-of-sight coverage, reachable free space, connectivity, localization, "
        "safe paths. Exit 0 all pass, 1 a check failed, 2 bad input.", add_help=add_help)
    if add_help:
        p.add_argument("--version", action="version", version=f"{prog} (uwcover {__version__})")
    p.add_argument("deployment", type=path_arg, help="deployment.json (uwcover.deployment/1) or a CSV of x,y,z,r_dc")
    p.add_argument("--scene", type=path_arg, help="scene TOML or the name of a bundled scene (required for a CSV; "
                                              "overrides the one the JSON names)")
    p.add_argument("--resolution", type=_positive, default=1.0, metavar="H", help="voxel edge [m] (default 1)")
    p.add_argument("--certify", type=_positive, default=None, metavar="EPS",
                   help="also certify coverage with an octree down to cells of EPS m")
    p.add_argument("--coarse", action="store_true",
                   help="accept voxels larger than a quarter of the smallest r_dc (an "
                   "inconclusive verdict: holes smaller than a voxel go unseen)")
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
    p.add_argument("--body-radius", type=_nonnegative, default=None, metavar="M",
                   help="the robot's radius [m] for the reachable positions (default: the scene's "
                        "sensing.body_radius)")
    add_cluster_flags(p)
    p.add_argument("--require-uplink", action="store_true",
                   help="fail when a robot has no directed route back to a first robot")
    p.add_argument("--json", type=path_arg, metavar="FILE", help="write the verdict as JSON")
    p.add_argument("--rrd", type=path_arg, metavar="FILE", help="write a Rerun recording of the verdict")
    p.add_argument("--force", action="store_true", help="verify even when the scene file changed since the run")
    add_output_flags(p)
    return p


def load_inputs(args: argparse.Namespace):
    """The deployment and its scene, checked against each other. Raises :class:`InputError`."""
    from uwcover import deployment as dio
    from uwcover.files import referenced_files_sha256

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
    if args.scene is None:  # a path inside the file: stat it, never open a FIFO or a device
        named_scene_file(path, scene_path)
    if args.scene is not None:  # a path or a bundled scene's name, by the rule load_scene follows
        from uwcover.scene.load import scene_path as resolve

        try:
            scene_path = args.scene = resolve(args.scene)
        except InputError as err:
            raise InputError(args.scene, "--scene", err.problem) from None
    scene = load_scene(scene_path)
    mismatch = dep.scene_sha256 is not None and dep.scene_sha256 != "" and dep.scene_sha256 != scene.sha256
    if mismatch and not args.force:
        raise InputError(path, "scene_sha256", f"{dep.scene_sha256[:12]}... does not match {scene_path} "
                         f"({scene.sha256[:12]}...): the scene changed since the run; --force verifies anyway")
    if dep.files_sha256 is not None:
        now = referenced_files_sha256(scene)
        changed = sorted(set(now) ^ set(dep.files_sha256)) + sorted(
            k for k in now if k in dep.files_sha256 and now[k] != dep.files_sha256[k])
        if changed and not args.force:
            raise InputError(path, "files_sha256", f"{changed[0]} (named by {scene_path}) changed since "
                             "the run" + (f", and {len(changed) - 1} more" if len(changed) > 1 else "")
                             + "; --force verifies anyway")
        mismatch = mismatch or bool(changed)
    return dep, scene, mismatch


def on_cluster(args: argparse.Namespace):
    """A context giving the Dask client of ``--scheduler`` or of a local cluster of
    ``--workers`` (closed on the way out), or ``None`` (this process)."""
    import contextlib

    if not (args.scheduler or args.workers):
        return contextlib.nullcontext()
    from uwcover_verify.distributed import cluster

    log.info("slabs on %s", f"the Dask scheduler {args.scheduler}" if args.scheduler
             else f"a local cluster of {args.workers} workers")
    return cluster(args.workers, args.scheduler)


def workers(client) -> int:
    """The workers of a Dask client's cluster."""
    return len(client.scheduler_info(n_workers=-1).get("workers", {}))


def named_scene_file(deployment: Path, scene_path: Path) -> None:
    """The scene a deployment names must be a regular file: a FIFO would block ``open``
    until someone writes to it, a device may never end. Raises :class:`InputError` naming the
    deployment's ``scene`` key."""
    from uwcover.scene.load import regular_file

    try:
        regular_file(scene_path, lambda key, problem: InputError(deployment, key, problem), "scene")
    except OSError as err:
        raise InputError(deployment, "scene", f"cannot open {scene_path}: {err.strerror or err}") from None


def refuse_outputs(args: argparse.Namespace, scene, inputs: list[Path]) -> None:
    """``--json`` and ``--rrd`` must be writable paths that are none of the inputs."""
    from uwcover.files import check_target, referenced_files, refuse_inputs

    for flag, out in (("--json", args.json), ("--rrd", args.rrd)):
        if out is None:
            continue
        check_target(out, flag)
        refuse_inputs(out, [*inputs, *referenced_files(scene).values()], flag)
    if args.json is not None and args.rrd is not None and str(args.json) != "-" \
            and Path(args.json) == Path(args.rrd):
        raise InputError("--rrd", "", "is the same file as --json")


def main(argv: list[str] | None = None, prog: str = "verify", *, last: bool | None = None) -> int:
    """The verifier's command line, under one guard: 2 for bad input, 3 (with the traceback
    in a file) for an internal error, 130 for Ctrl-C, 143 for SIGTERM, 141 when stdout's
    reader left (``| head``). ``last`` (default: ``argv is None``, the process's own command
    line): the process ends after this call, so SIGTERM is raised like Ctrl-C, a closed stdout
    ends the process quietly, and a Ctrl-C after the work ends it at once
    (:func:`uwcover.errors.settle_late_interrupts`)."""
    from uwcover.errors import (EXIT_PIPE, MissingExtra, interrupt_status, quiet_stdout, say,
                                settle_late_interrupts, stdout_lost, take_signals)
    from uwcover.files import OutputError, save_traceback

    last = argv is None if last is None else last
    settle = settle_late_interrupts if last else (lambda: None)
    try:
        try:
            if last:
                take_signals()
                quiet_stdout()
            status = _main(argv, prog)
            return EXIT_PIPE if stdout_lost() else status
        finally:  # however the work ends; an interrupt before this settles is caught just below
            settle()
    except KeyboardInterrupt as err:  # Ctrl-C, and SIGTERM (Terminated)
        settle()
        code, word = interrupt_status(err)
        say(f"\n{prog}: {word}")
        return code
    except (InputError, OutputError, MissingExtra) as err:
        say(f"{prog}: {err}")
        return EXIT_INPUT
    except BrokenPipeError:  # the reader left (| head) while bytes went to stdout's buffer
        stdout_lost()
        return EXIT_PIPE
    except MemoryError:
        say(f"{prog}: out of memory: try a coarser --resolution or --max-memory")
        return EXIT_INPUT
    except SystemExit:
        raise
    except BaseException as err:  # noqa: BLE001 - an internal error: one line, traceback saved
        where = save_traceback()
        text = str(err).splitlines()[0][:300] if str(err) else ""
        say(f"{prog}: internal error: {type(err).__name__}: {text} (traceback in {where})")
        return EXIT_INTERNAL


def _main(argv: list[str] | None, prog: str) -> int:
    from uwcover.errors import echo, progress_bar, setup_output

    try:
        args = parser(prog).parse_args(argv)
    except SystemExit as exit_:  # argparse: --help (0) or a usage error (2)
        return int(exit_.code or 0) if not isinstance(exit_.code, str) else EXIT_INPUT
    setup_output(args.quiet, args.verbose, prog=prog)
    dep, scene, mismatch = load_inputs(args)
    log.info("deployment %s: %d robots placed; scene %s (%s)", args.deployment, len(dep.placed()),
             scene.name, scene.path)
    if mismatch:
        echo(f"{prog}: warning: {args.deployment}: the scene or a file it names does not match "
             "the run; verifying anyway (--force)", file=sys.stderr)
    inputs = [args.deployment] + ([args.scene] if args.scene else []) + (
        [Path(dep.scene)] if dep.scene else [])
    refuse_outputs(args, scene, inputs)
    coarse = check_resolution(scene, [r.r_dc for r in dep.placed()], args.resolution, coarse=args.coarse,
                              certify=args.certify is not None)

    from uwcover_verify.blocks import DEFAULT_BLOCK_VOXELS
    from uwcover_verify.check import check

    block_voxels = args.block_voxels or DEFAULT_BLOCK_VOXELS
    if args.max_memory is not None:
        block_voxels = max(1, (args.max_memory - MIN_MEMORY) // BYTES_PER_BLOCK_VOXEL)
    log.info("voxels of %g m, slabs of at most %s voxels", args.resolution, f"{block_voxels:,}")
    t0 = time.perf_counter()
    try:
        with on_cluster(args) as client, progress_bar("verify") as bar:
            verdict = check(dep, scene, resolution=args.resolution, los=args.los, certify_eps=args.certify,
                            hole_tolerance=args.hole_tolerance, max_loc_error=args.max_loc_error,
                            progress=bar.stage if bar.on else None, require_uplink=args.require_uplink,
                            block_voxels=block_voxels, body_radius=args.body_radius, coarse=coarse,
                            client=client)
            on = "" if client is None else f" on {workers(client)} Dask workers"
    except ValueError as err:
        if not str(err).startswith("certify:"):
            raise
        raise InputError("--certify", "", str(err)) from None
    elapsed = time.perf_counter() - t0
    data = verdict.to_json()
    data["inputs"]["deployment"] = str(args.deployment)
    data["inputs"]["forced_scene_mismatch"] = bool(mismatch)
    data["inputs"]["coarse"] = bool(coarse)
    say = sys.stderr if str(args.json) == "-" else sys.stdout  # stdout is the JSON's alone
    log.info("verdict %s in %.2f s", "pass" if verdict.passed else "FAIL", elapsed)
    echo(verdict.summary(), file=say)
    if coarse:
        echo(f"{prog}: --coarse: voxels above a quarter of the smallest r_dc; the verdict is "
             "inconclusive", file=say)
    echo(f"verified in {elapsed:.2f} s" + (f" in {verdict.blocks} slabs" if verdict.blocks > 1 else "") + on,
         file=say)
    from uwcover.files import write_text

    if args.json is not None:
        write_text(args.json, json.dumps(data, indent=1, allow_nan=False) + "\n")
        if str(args.json) != "-":
            echo(f"wrote {args.json}")
    if args.rrd is not None:
        from uwcover_verify.record import write_recording

        write_verdict_recording(args.rrd, verdict, scene, write_recording)
        echo(f"wrote {args.rrd}", file=say)
    return EXIT_OK if verdict.passed else EXIT_FAILED


def write_verdict_recording(path: Path, verdict, scene, write_recording) -> None:
    """The verdict's Rerun recording, by the output rules of :mod:`uwcover.files`."""
    from uwcover.files import write_with

    write_with(path, lambda tmp: write_recording(tmp, verdict, scene), suffix=".rrd")
