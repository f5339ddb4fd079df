"""``uwcover run``: deploy robots on a scene, verify, repair, write the outputs."""
from __future__ import annotations

import argparse
import errno
import logging
from pathlib import Path

from uwcover.errors import InputError, path_arg
from uwcover.scene import POLICIES, Scene

log = logging.getLogger(__name__)


def add_parser(sub) -> None:
    run = sub.add_parser("run", help="deploy robots on a scene (Algorithm 1), record and verify",
                         description="Deploy robots on a scene (Algorithm 1), verify the result, "
                         "optionally repair its holes, and write deployment, verdict, recording "
                         "and figure into one folder.")
    run.add_argument("scene", type=path_arg, help="scene TOML file, or the name of a bundled scene "
                     "(uwcover scenes)")
    run.add_argument("--out", type=path_arg, help="output folder (default $UWCOVER_OUT/<scene name>, "
                     "or runs/<scene name> when UWCOVER_OUT is not set)")
    run.add_argument("--seed", type=int, help="overrides the scene's seed")
    run.add_argument("--policy", choices=POLICIES, help="overrides policy.frontier")
    run.add_argument("--margin", type=float, help="overrides policy.margin [m]")
    run.add_argument("--break", dest="break_count", type=int, metavar="K",
                     help="overrides faults.break: K robots break after the network is built")
    run.add_argument("--rrd", type=path_arg, help="recording file (default OUT/recording.rrd; with --spawn "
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
    run.add_argument("--coarse", action="store_true",
                     help="accept verifier voxels above a quarter of the smallest r_dc (an "
                     "inconclusive verdict)")
    run.add_argument("--literal", action="store_true",
                     help="the paper's Algorithm 1 alone: no wall probes, no arrival correction, "
                     "no re-linking after failures, no repair; reports its holes")
    run.add_argument("--no-repair", action="store_true",
                     help="verify but do not send robots to the holes the verifier finds")
    run.add_argument("--repair", action="store_true", help=argparse.SUPPRESS)  # the default since 0.2
    run.add_argument("--repair-rounds", type=int, default=None, metavar="N",
                     help="at most N verify-and-repair rounds (default 10)")
    # The verifier's slabs on a Dask cluster, as `uwcover verify`'s flags (not imported from
    # it: building the parser must not load the verifier, `uwcover --help` stays light).
    where = run.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, default=None, metavar="N",
                       help="verify the slabs on a local Dask cluster of N single-threaded worker "
                       "processes (0: this process, the default); same verdict; needs the study extra")
    where.add_argument("--scheduler", metavar="ADDR",
                       help="verify the slabs on the workers of a running Dask scheduler, "
                       "tcp://HOST:PORT; same verdict")
    run.set_defaults(func=_run)


def output_root() -> Path:
    """Where a run writes when ``--out`` is not given: ``$UWCOVER_OUT``, else ``runs``."""
    from uwcover.cli import ENV_OUT, env_default

    root = env_default(ENV_OUT)
    return Path(root) if root is not None else Path("runs")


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
    """Every check of the flags and the outputs comes before the engine starts: a bad flag,
    an output folder that cannot be written or one that another run holds is exit 2 at once.
    The outputs are written into a staging folder and published together at the end
    (:func:`uwcover.files.publish`)."""
    import math

    from uwcover import deployment as deployment_io
    from uwcover import pipeline
    from uwcover.cli import EXIT_FAILED, EXIT_OK, scene_path
    from uwcover.errors import echo, progress_bar
    from uwcover.files import (RUN_OUTPUTS, OutputError, Publication, check_target, is_special,
                               publish, referenced_files, referenced_files_sha256, refuse_inputs,
                               write_text)

    scene = apply_overrides(pipeline.load(scene_path(args.scene)), args)
    if not (math.isfinite(args.resolution) and args.resolution > 0):
        raise InputError("--resolution", "", f"must be a finite number > 0, got {args.resolution}")
    if args.repair and (args.no_verify or args.no_repair or args.literal):
        raise InputError("--repair", "", "cannot go with --no-verify, --no-repair or --literal")
    if args.repair_rounds is not None and args.repair_rounds < 1:
        raise InputError("--repair-rounds", "", f"must be >= 1, got {args.repair_rounds}")
    if args.workers is not None and args.workers < 0:
        raise InputError("--workers", "", f"must be >= 0, got {args.workers}")
    if not args.no_verify:
        from uwcover_verify.cli import check_resolution

        check_resolution(scene, [spec.r_dc for ship in scene.ships for spec in ship.robots],
                         args.resolution, coarse=args.coarse, certify=False)
    out = args.out or output_root() / scene.name
    log.info("scene %s from %s (sha256 %s...), seed %d; output folder %s", scene.name, scene.path,
             scene.sha256[:12], scene.seed, out)
    inputs = [p for p in [scene.path, *referenced_files(scene).values()] if p is not None]
    refuse_inputs(out, inputs, "--out")
    live = args.spawn or args.connect is not None
    if args.rrd is not None:
        check_target(args.rrd, "--rrd")
        refuse_inputs(args.rrd, inputs, "--rrd")
        if any(files_equal(args.rrd, Path(out) / n) for n in RUN_OUTPUTS if n != "recording.rrd"):
            raise OutputError(f"--rrd {args.rrd}", "", "would overwrite another output of the run")
    pub = Publication(out, RUN_OUTPUTS)  # the lock, and a fresh staging folder
    with pub:
        recorder = rrd = staged_rrd = None
        if not args.no_record and (args.rrd is not None or not live):
            rrd = args.rrd or out / "recording.rrd"
            in_out = files_equal(rrd, Path(out) / "recording.rrd")
            staged_rrd = pub.path("recording.rrd") if in_out else pub.path(rrd)
        drain = Drain(pub.stage / "recording.fifo", staged_rrd, rrd) if staged_rrd is not None else None
        ended = False
        try:
            if not args.no_record and (live or rrd is not None):
                from uwcover.sinks.recording import Recorder

                recorder = _recording(lambda: Recorder(
                    scene, rrd=drain.fifo if drain else None, spawn=args.spawn, connect=args.connect,
                    sonar_rays=args.sonar_rays), rrd)
            from uwcover_verify.cli import on_cluster

            with on_cluster(args) as client, progress_bar("verify") as bar:
                result = _recording(lambda: pipeline.deploy(
                    scene, verify=not args.no_verify, repair=not (args.no_verify or args.no_repair),
                    literal=args.literal, repair_rounds=args.repair_rounds or pipeline.DEFAULT_REPAIR_ROUNDS,
                    resolution=args.resolution, coarse=args.coarse, record=recorder, log=bar.echo,
                    progress=bar.stage if bar.on else None, client=client), rrd)
            ended = True
        finally:
            if drain is not None:
                # Interrupted or failed, the recording goes with the staging folder: no wait
                # for a writer that may never close (a Recorder half built when Ctrl-C came).
                drain.close(wait=DRAIN_WAIT if ended else ABANDON_WAIT)
        if drain is not None:
            drain.raise_error()
        if staged_rrd is not None and not is_special(staged_rrd):
            check_recording(staged_rrd, rrd)
        if result.deployment.files_sha256 is None:
            result.deployment.files_sha256 = referenced_files_sha256(scene) or None
        writers = {"deployment.json": lambda p: deployment_io.write(result.deployment, p, relative_to=out)}
        if result.verdict is not None:
            import json

            verdict = result.verdict.to_json()
            if args.coarse:
                verdict["inputs"]["coarse"] = True
            writers["verdict.json"] = lambda p: write_text(p, json.dumps(verdict, indent=1, allow_nan=False) + "\n")
        if not args.no_plot:
            from uwcover.sinks.figure import plot_deployment

            writers["figure.png"] = lambda p: plot_deployment(result.deployment, result.scene, p,
                                                              verdict=result.verdict)
        written = publish(out, writers, publication=pub)
    log.info("engine %.2f s, verifier %.2f s, %d repair rounds; published %s", result.engine_s,
             result.verify_s, len(result.rounds), ", ".join(p.name for p in written))
    if result.verdict is not None:
        echo(result.verdict.summary())
    names = [p.name for p in written]
    shown = [p for p in written if p.parent == Path(out) and p.name != "recording.rrd"]
    order = shown[:2] + ([rrd] if rrd is not None and (Path(rrd).name in names or is_special(rrd)) else []) + shown[2:]
    for path in order:
        echo(f"wrote {path}")
    return EXIT_OK if result.passed in (None, True) else EXIT_FAILED


#: Seconds :meth:`Drain.close` waits for the recording's last bytes after a whole run, and
#: after an interrupted or failed one (whose recording is discarded).
DRAIN_WAIT, ABANDON_WAIT = 60.0, 1.0
#: The recording's FIFO is made this big [bytes] (Linux), and the drain takes what it holds
#: every DRAIN_PAUSE seconds: a 2,000-robot run writes 20 MB in about 3 s, some 0.35 MB a
#: round. Where the FIFO cannot be made this big, the drain does not pause.
DRAIN_PIPE, DRAIN_PAUSE = 1 << 20, 0.05


def _grow_pipe(fd: int) -> bool:
    """Make the pipe at ``fd`` :data:`DRAIN_PIPE` bytes big; whether the system let it."""
    try:
        import fcntl

        return fcntl.fcntl(fd, fcntl.F_SETPIPE_SZ, DRAIN_PIPE) >= DRAIN_PIPE
    except (ImportError, AttributeError, OSError):
        return False


def _write_all(fd: int, block: bytes) -> None:
    import os

    view = memoryview(block)
    while view:
        view = view[os.write(fd, view):]


class Drain:
    """The recording's bytes pass through a FIFO that this process reads and writes to
    ``target``: Rerun never writes to the disk itself, so a full disk or a failing device
    is an error here (exit 2 naming the file) instead of a recorder that waits forever."""

    def __init__(self, fifo: Path, target: Path, shown: Path, pause: float = DRAIN_PAUSE):
        import os
        import threading

        self.fifo, self.target, self.shown = Path(fifo), Path(target), shown
        self.pause = pause
        self.rounds = 0  # transfers that moved bytes
        self.error: OSError | None = None
        self._wake = threading.Event()  # set by close(): no more pauses
        os.mkfifo(self.fifo)
        self._thread = threading.Thread(target=self._run, name="rrd-drain", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        """Move the bytes in rounds: wait ``pause`` seconds (:data:`DRAIN_PAUSE`), then take
        all the FIFO holds (made :data:`DRAIN_PIPE` bytes big) into the file in the kernel
        (``os.splice``, where there is one). This thread wakes about 1 / DRAIN_PAUSE times a
        second, not once per write of Rerun's (about one a chunk, a few thousand in a big
        run): each wake-up takes the GIL from the engine's thread, which on a busy machine
        may then wait to get it back."""
        import os

        try:
            src = os.open(self.fifo, os.O_RDONLY)  # until the recorder opens its end
        except OSError as err:
            self.error = err
            return
        dst = None
        try:
            pause = self.pause if _grow_pipe(src) else 0.0  # else a small FIFO fills at once
            try:
                dst = os.open(self.target, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o666)
            except OSError as err:
                self.error = err
            splice = getattr(os, "splice", None)
            while True:
                moved = None
                if dst is not None and self.error is None and splice is not None:
                    try:
                        moved = splice(src, dst, DRAIN_PIPE)
                    except OSError as err:
                        if err.errno not in (errno.EINVAL, errno.ENOSYS, errno.EOPNOTSUPP):
                            self.error = err  # a full disk, a failing device: drain on
                        splice = None  # not between these two files: read and write
                        continue
                else:
                    block = os.read(src, DRAIN_PIPE)
                    moved = len(block)
                    if block and dst is not None and self.error is None:
                        try:
                            _write_all(dst, block)
                        except OSError as err:
                            self.error = err
                if not moved:
                    break  # the writer closed its end: all is here
                self.rounds += 1
                if pause:
                    self._wake.wait(pause)
        except OSError as err:
            self.error = self.error or err
        finally:
            os.close(src)
            if dst is not None:
                try:
                    os.close(dst)
                except OSError as err:
                    self.error = self.error or err

    def close(self, wait: float = DRAIN_WAIT) -> None:
        """Wait, at most ``wait`` seconds, for the writer's end of the FIFO to close (the
        recorder is closed by now); if it never opened, open it here so the reader ends. A
        reader still waiting after that keeps draining (a daemon thread), so a writer left
        open never blocks on a full FIFO."""
        import os

        self._wake.set()  # the recorder is closed: what is left goes out without a pause
        if self._thread.is_alive():
            try:
                fd = os.open(self.fifo, os.O_WRONLY | os.O_NONBLOCK)
                os.close(fd)
            except OSError:
                pass
        self._thread.join(timeout=wait)
        self.fifo.unlink(missing_ok=True)

    def raise_error(self) -> None:
        from uwcover.files import OutputError

        if self.error is not None:
            raise OutputError(self.shown, "", f"cannot write the recording: "
                              f"{self.error.strerror or self.error}")
        if self._thread.is_alive():
            raise OutputError(self.shown, "", "the recording did not finish writing")


def files_equal(a: Path, b: Path) -> bool:
    """``a`` and ``b`` are one path (whether or not the file exists yet)."""
    import os

    return os.path.realpath(a) == os.path.realpath(b)


def _recording(work, rrd):
    """``work()``, with Rerun's write errors (a full disk, an unwritable device) as
    :class:`~uwcover.files.OutputError` naming the recording."""
    from uwcover.files import OutputError

    try:
        return work()
    except RuntimeError as err:
        text = str(err)
        if rrd is not None and ("os error" in text or "Failed to write" in text or "No space" in text):
            raise OutputError(rrd, "", f"cannot write the recording: {text.splitlines()[0][:200]}") from None
        raise


def check_recording(staged: Path, rrd: Path) -> None:
    """The recording at ``staged`` must be a whole ``.rrd`` (Rerun writes its footer last; a
    full disk truncates it without an error). Raises :class:`~uwcover.files.OutputError`."""
    from uwcover.files import OutputError
    from uwcover.sinks.recording import rrd_whole

    try:
        whole = rrd_whole(staged)
    except OSError:
        whole = False
    if not whole:
        raise OutputError(rrd, "", "the recording was not written whole (disk full?): "
                          "it does not end with Rerun's footer")
