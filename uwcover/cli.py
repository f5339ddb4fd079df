"""The ``uwcover`` command: run, verify, estimate, plot.

Exit status: 0 success (and, for ``verify`` and ``run``, every check passed), 1 a check
failed, 2 bad input (one line on stderr naming the file, the key and the problem).
"""
from __future__ import annotations

import argparse
import dataclasses
import os
import sys
import time
from pathlib import Path

from uwcover.scene import InputError, Scene, load_scene
from uwcover.scene.load import POLICIES

EXIT_OK, EXIT_FAILED, EXIT_INPUT = 0, 1, 2


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] == "verify":  # the verifier owns its own flags
        from verify.cli import main as verify_main

        return verify_main(argv[1:])
    args = _parser().parse_args(argv)
    try:
        return args.func(args)
    except InputError as err:
        print(f"uwcover: {err}", file=sys.stderr)
        return EXIT_INPUT
    except BrokenPipeError:  # the reader left (| head): stop quietly, as other tools do
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_FAILED


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="uwcover", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    run = sub.add_parser("run", help="deploy robots on a scene (Algorithm 1), record and verify")
    run.add_argument("scene", type=Path, help="scene TOML file")
    run.add_argument("--out", type=Path, help="output folder (default runs/<scene name>)")
    run.add_argument("--seed", type=int, help="overrides the scene's seed")
    run.add_argument("--policy", choices=POLICIES, help="overrides policy.frontier")
    run.add_argument("--margin", type=float, help="overrides policy.margin [m]")
    run.add_argument("--break", dest="break_count", type=int, metavar="K",
                     help="overrides faults.break: K robots break after the network is built")
    live = run.add_mutually_exclusive_group()
    live.add_argument("--rrd", type=Path, help="recording file (default OUT/recording.rrd)")
    live.add_argument("--spawn", action="store_true", help="stream to a new Rerun viewer")
    live.add_argument("--connect", metavar="ADDR", help="stream to a running Rerun viewer (gRPC URL)")
    run.add_argument("--no-record", action="store_true", help="write no recording")
    run.add_argument("--no-verify", action="store_true", help="skip the verifier")
    run.add_argument("--no-plot", action="store_true", help="write no figure")
    run.add_argument("--resolution", type=float, default=1.0, help="verifier voxel size [m] (default 1)")
    run.add_argument("--repair", action="store_true",
                     help="send robots to the holes the verifier finds, then verify again")
    run.add_argument("--repair-rounds", type=int, default=5, metavar="N",
                     help="at most N verify-and-repair rounds (default 5)")
    run.set_defaults(func=_run)

    sub.add_parser("verify", help="check a deployment (see `uwcover verify --help`)")

    est = sub.add_parser("estimate", help="estimate the robots a workspace needs (Section 4.1)")
    est.add_argument("scene", type=Path)
    est.add_argument("--seeds", type=int, default=20, help="runs, seeds scene.seed + 0..N-1 (default 20)")
    est.add_argument("--policy", choices=(*POLICIES, "all"), help="frontier policy (default: the scene's)")
    est.set_defaults(func=_estimate)

    stats = sub.add_parser("stats", help="robots moved and mission time over seeds (Section 4)")
    stats.add_argument("scene", type=Path)
    stats.add_argument("--seeds", type=int, default=20, help="runs, seeds scene.seed + 0..N-1 (default 20)")
    stats.add_argument("--policy", choices=(*POLICIES, "all"), help="frontier policy (default: the scene's)")
    stats.set_defaults(func=_stats)

    plot = sub.add_parser("plot", help="draw a deployment to a PNG")
    plot.add_argument("deployment", type=Path)
    plot.add_argument("-o", "--output", type=Path, required=True)
    plot.add_argument("--scene", type=Path, help="overrides the scene the deployment names")
    plot.set_defaults(func=_plot)
    return p


def apply_overrides(scene: Scene, args: argparse.Namespace) -> Scene:
    """Flags override scene keys (every flag has a scene key)."""
    if args.seed is not None:
        if args.seed < 0:
            raise InputError("--seed", "", f"must be >= 0, got {args.seed}")
        scene = dataclasses.replace(scene, seed=args.seed)
    policy = scene.policy
    if args.policy is not None:
        policy = dataclasses.replace(policy, frontier=args.policy)
    if args.margin is not None:
        smallest = min(spec.r_dc for ship in scene.ships for spec in ship.robots)
        if not 0 <= args.margin < smallest:
            raise InputError("--margin", "", f"must be >= 0 and below the smallest r_dc "
                             f"({smallest:g} m), got {args.margin}")
        policy = dataclasses.replace(policy, margin=args.margin)
    scene = dataclasses.replace(scene, policy=policy)
    if args.break_count is not None:
        if args.break_count < 0:
            raise InputError("--break", "", f"must be >= 0, got {args.break_count}")
        scene = dataclasses.replace(scene, faults=dataclasses.replace(scene.faults, break_count=args.break_count,
                                                                      break_ids=()))
    return scene


def _run(args: argparse.Namespace) -> int:
    from uwcover import deployment as deployment_io
    from uwcover.engine import Engine

    scene = apply_overrides(load_scene(args.scene), args)
    if not args.resolution > 0:
        raise InputError("--resolution", "", f"must be > 0, got {args.resolution}")
    if args.repair and args.no_verify:
        raise InputError("--repair", "", "needs the verifier; drop --no-verify")
    if args.repair_rounds < 1:
        raise InputError("--repair-rounds", "", f"must be >= 1, got {args.repair_rounds}")
    out = args.out or Path("runs") / scene.name
    out.mkdir(parents=True, exist_ok=True)
    recorder = None
    if not args.no_record:
        from uwcover.record import Recorder

        recorder = Recorder(scene, rrd=None if (args.spawn or args.connect) else (args.rrd or out / "recording.rrd"),
                            spawn=args.spawn, connect=args.connect)
    t0 = time.perf_counter()
    engine = Engine(scene, recorder)
    dep = engine.run()
    wall = time.perf_counter() - t0
    print(summary(dep, wall))
    status = EXIT_OK
    verdict = None
    if not args.no_verify:
        import verify

        verdict = _verify(verify, dep, scene, args.resolution)
        rounds = 0
        while args.repair and not verdict.passed and rounds < args.repair_rounds:
            # Geometric holes first (Theorem 4); then the holes behind obstacles.
            see = not verdict.holes.holes
            points = hole_points(verdict, line_of_sight=see)
            dropped = sum(s.dropped for s in dep.ships)
            if len(points) == 0:
                break
            rounds += 1
            t0 = time.perf_counter()
            dep = engine.repair(points, see=see)
            wall += time.perf_counter() - t0
            added = sum(s.dropped for s in dep.ships) - dropped
            kind = "line-of-sight holes" if see else "holes"
            print(f"repair round {rounds}: {len(points)} points in {kind}, {added} robots sent")
            if added == 0:
                break
            verdict = _verify(verify, dep, scene, args.resolution)
        if rounds:
            print(f"after {rounds} repair round{'s' if rounds > 1 else ''}:")
            print(summary(dep, wall))
        _write_json(out / "verdict.json", verdict.to_json())
        if recorder is not None:
            from verify.record import log_verdict

            log_verdict(recorder.stream, verdict, scene, prefix="world/verify")  # in the 3D view
        status = EXIT_OK if verdict.passed else EXIT_FAILED
    deployment_io.write(dep, out / "deployment.json")
    print(f"wrote {out / 'deployment.json'}")
    if verdict is not None:
        print(verdict.summary())
        print(f"wrote {out / 'verdict.json'}")
    if recorder is not None:
        recorder.close()
        if not (args.spawn or args.connect):
            print(f"wrote {args.rrd or out / 'recording.rrd'}")
    if not args.no_plot:
        from uwcover.plot import plot_deployment

        plot_deployment(dep, scene, out / "figure.png", verdict=verdict)
        print(f"wrote {out / 'figure.png'}")
    return status


def _verify(verify, dep, scene: Scene, resolution: float):
    t0 = time.perf_counter()
    verdict = verify.check(dep, scene, resolution=resolution)
    print(f"verified in {time.perf_counter() - t0:.2f} s: {'pass' if verdict.passed else 'FAIL'}"
          + ("" if verdict.passed else f" ({', '.join(verdict.failed_checks)})"))
    return verdict


def hole_points(verdict, line_of_sight: bool = False, per_hole: int = 64) -> "np.ndarray":
    """Points for the repair loop: for each reachable hole (geometric, or line-of-sight
    ones), largest first, up to ``per_hole`` of its voxel centres, the one nearest its
    centroid first, then spread over the hole (farthest-point order, so a thin shadow sheet
    gets points along its length). ``(k, 3) float`` [m]."""
    import numpy as np

    hs = verdict.los_holes if line_of_sight else verdict.holes
    if hs is None:
        return np.zeros((0, 3))
    centres = hs.centres
    points = []
    for k, hole in enumerate(hs.holes):
        if not hole.reachable:
            continue
        mine = centres[hs.component == k]
        picked = [int(np.argmin(np.linalg.norm(mine - np.array(hole.centroid), axis=1)))]
        far = np.linalg.norm(mine - mine[picked[0]], axis=1)
        while len(picked) < min(per_hole, len(mine)) and far.max() > 0:
            picked.append(int(np.argmax(far)))
            far = np.minimum(far, np.linalg.norm(mine - mine[picked[-1]], axis=1))
        points.extend(mine[picked])
    return np.array(points, dtype=float).reshape(-1, 3)


def summary(dep, wall_s: float) -> str:
    """The short run summary ``uwcover run`` prints."""
    dropped = sum(s.dropped for s in dep.ships)
    moved = sum(1 for r in dep.robots if r.status != "in_ship" and r.host is not None)
    broken = sum(1 for r in dep.robots if r.status == "broken")
    lines = [
        f"status            {dep.status} ({dep.frontier_left} frontierPoints left)",
        f"robots dropped    {dropped} of {sum(s.robots for s in dep.ships)}"
        + "".join(f"  [{s.name}: {s.dropped}]" for s in dep.ships),
        f"robots moved      {moved}" + (f"  ({broken} broken)" if broken else ""),
        f"mission time      {dep.mission_time_s:.0f} s (simulated)",
        f"pings             {dep.pings.get('total', 0)}  (neighbour {dep.pings.get('neighbor', 0)}, "
        f"broadcast {dep.pings.get('broadcast', 0)}, report {dep.pings.get('report', 0)}, "
        f"repair {dep.pings.get('repair', 0)}; reports with no route back: {dep.reports_lost})",
        f"wall time         {wall_s:.2f} s",
    ]
    return "\n".join(lines)


def _estimate(args: argparse.Namespace) -> int:
    from uwcover.estimate import HEADER, estimate

    if args.seeds < 1:
        raise InputError("--seeds", "", f"must be >= 1, got {args.seeds}")
    scene = load_scene(args.scene)
    policies = POLICIES if args.policy == "all" else (args.policy or scene.policy.frontier,)
    print(f"{scene.name}: robots dropped until no frontierPoint is left, obstacles removed "
          f"(Section 4.1)")
    print(HEADER)
    for policy in policies:
        result = estimate(scene, args.seeds, policy, progress=_progress(policy))
        print(result.row() + (f"  ({result.exhausted} runs ran out of robots)" if result.exhausted else ""))
    return EXIT_OK


def _stats(args: argparse.Namespace) -> int:
    from uwcover.estimate import STATS_HEADER, seed_stats

    if args.seeds < 1:
        raise InputError("--seeds", "", f"must be >= 1, got {args.seeds}")
    scene = load_scene(args.scene)
    policies = POLICIES if args.policy == "all" else (args.policy or scene.policy.frontier,)
    print(f"{scene.name}: robots that moved and mission time (simulated) per run")
    print(STATS_HEADER)
    for policy in policies:
        print(seed_stats(scene, args.seeds, policy, progress=_progress(policy)).row())
    return EXIT_OK


def _progress(label: str):
    """Runs done, on one stderr line that rewrites itself; nothing when stderr is no terminal."""
    if not sys.stderr.isatty():
        return None

    def show(done: int, total: int) -> None:
        end = "\r" if done < total else "\r" + " " * 40 + "\r"
        print(f"{label}: run {done}/{total}", end=end, file=sys.stderr, flush=True)

    return show


def _plot(args: argparse.Namespace) -> int:
    from uwcover import deployment as deployment_io
    from uwcover.plot import plot_deployment

    dep = deployment_io.read(args.deployment)
    scene_path = args.scene or (Path(dep.scene) if dep.scene else None)
    if scene_path is None:
        raise InputError(args.deployment, "scene", "the deployment names no scene; pass --scene")
    plot_deployment(dep, load_scene(scene_path), args.output)
    print(f"wrote {args.output}")
    return EXIT_OK


def _write_json(path: Path, data: dict) -> None:
    import json

    from uwcover.deployment import write_text_atomic

    write_text_atomic(path, json.dumps(data, indent=1, allow_nan=False) + "\n")


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
