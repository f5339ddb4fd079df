"""``uwcover run``: deploy robots on a scene, verify, repair, write the outputs."""
from __future__ import annotations

import argparse
from pathlib import Path

from uwcover.errors import InputError
from uwcover.scene import POLICIES, Scene


def add_parser(sub) -> None:
    run = sub.add_parser("run", help="deploy robots on a scene (Algorithm 1), record and verify",
                         description="Deploy robots on a scene (Algorithm 1), verify the result, "
                         "optionally repair its holes, and write deployment, verdict, recording "
                         "and figure into one folder.")
    run.add_argument("scene", type=Path, help="scene TOML file")
    run.add_argument("--out", type=Path, help="output folder (default runs/<scene name>)")
    run.add_argument("--seed", type=int, help="overrides the scene's seed")
    run.add_argument("--policy", choices=POLICIES, help="overrides policy.frontier")
    run.add_argument("--margin", type=float, help="overrides policy.margin [m]")
    run.add_argument("--break", dest="break_count", type=int, metavar="K",
                     help="overrides faults.break: K robots break after the network is built")
    run.add_argument("--rrd", type=Path, help="recording file (default OUT/recording.rrd; with --spawn "
                     "or --connect, written only when given)")
    live = run.add_mutually_exclusive_group()
    live.add_argument("--spawn", action="store_true", help="stream to a new Rerun viewer (needs a display)")
    live.add_argument("--connect", metavar="ADDR",
                      help="stream to a running Rerun viewer: rerun+http://HOST:PORT/proxy, HOST:PORT or PORT")
    run.add_argument("--sonar-rays", action="store_true",
                     help="record the newest robot's sonar rays that found free space (world/sonar)")
    run.add_argument("--no-record", action="store_true", help="write no recording")
    run.add_argument("--no-verify", action="store_true", help="skip the verifier")
    run.add_argument("--no-plot", action="store_true", help="write no figure")
    run.add_argument("--resolution", type=float, default=1.0, help="verifier voxel size [m] (default 1)")
    run.add_argument("--literal", action="store_true",
                     help="the paper's Algorithm 1 alone: no wall probes, no arrival correction, "
                     "no re-linking after failures, no repair; reports its holes")
    run.add_argument("--no-repair", action="store_true",
                     help="verify but do not send robots to the holes the verifier finds")
    run.add_argument("--repair", action="store_true", help=argparse.SUPPRESS)  # the default since 0.2
    run.add_argument("--repair-rounds", type=int, default=None, metavar="N",
                     help="at most N verify-and-repair rounds (default 10)")
    run.set_defaults(func=_run)


#: Flag -> the scene key it overrides (every flag has a scene key).
OVERRIDES = {"seed": "seed", "policy": "policy.frontier", "margin": "policy.margin",
             "break_count": "faults.break"}


def apply_overrides(scene: Scene, args: argparse.Namespace) -> Scene:
    """Flags override scene keys, validated exactly as the file's keys are
    (:meth:`~uwcover.scene.Scene.with_`); an error names the flag."""
    changes = {key: getattr(args, flag) for flag, key in OVERRIDES.items() if getattr(args, flag) is not None}
    if not changes:
        return scene
    try:
        return scene.with_(**changes)
    except InputError as err:
        flags = [f"--{f.replace('_count', '')}" for f, k in OVERRIDES.items() if k == err.key]
        if not flags:
            raise
        raise InputError(flags[0], "", f"{err.problem} (scene key {err.key})") from None


def _run(args: argparse.Namespace) -> int:
    from uwcover import pipeline
    from uwcover.cli import EXIT_FAILED, EXIT_OK

    scene = apply_overrides(pipeline.load(args.scene), args)
    if not args.resolution > 0:
        raise InputError("--resolution", "", f"must be > 0, got {args.resolution}")
    if args.repair and (args.no_verify or args.no_repair or args.literal):
        raise InputError("--repair", "", "cannot go with --no-verify, --no-repair or --literal")
    if args.repair_rounds is not None and args.repair_rounds < 1:
        raise InputError("--repair-rounds", "", f"must be >= 1, got {args.repair_rounds}")
    out = args.out or Path("runs") / scene.name
    out.mkdir(parents=True, exist_ok=True)
    recorder = rrd = None
    if not args.no_record:
        from uwcover.sinks.recording import Recorder

        live = args.spawn or args.connect is not None
        rrd = args.rrd if live else (args.rrd or out / "recording.rrd")
        recorder = Recorder(scene, rrd=rrd, spawn=args.spawn, connect=args.connect,
                            sonar_rays=args.sonar_rays)
    result = pipeline.deploy(scene, verify=not args.no_verify,
                             repair=not (args.no_verify or args.no_repair), literal=args.literal,
                             repair_rounds=args.repair_rounds or pipeline.DEFAULT_REPAIR_ROUNDS,
                             resolution=args.resolution, record=recorder, log=print)
    written = pipeline.write_outputs(result, out, plot=not args.no_plot)
    if result.verdict is not None:
        print(result.verdict.summary())
    for path in written[:2] + ([rrd] if rrd is not None else []) + written[2:]:
        print(f"wrote {path}")
    return EXIT_OK if result.passed in (None, True) else EXIT_FAILED
