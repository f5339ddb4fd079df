"""``uwcover estimate`` (Section 4.1) and ``uwcover stats`` (Section 4): figures over seeds."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from uwcover.errors import InputError
from uwcover.scene import POLICIES


def add_parsers(sub) -> None:
    est = sub.add_parser("estimate", help="estimate the robots a workspace needs (Section 4.1)",
                         description="Robots dropped until no frontierPoint is left, with every "
                         "obstacle removed and an unlimited supply, over several seeds (Section 4.1).")
    est.add_argument("scene", type=Path)
    est.add_argument("--seeds", type=int, default=20, help="runs, seeds scene.seed + 0..N-1 (default 20)")
    est.add_argument("--policy", choices=(*POLICIES, "all"), help="frontier policy (default: the scene's)")
    est.set_defaults(func=_estimate)

    stats = sub.add_parser("stats", help="robots moved and mission time over seeds (Section 4)",
                           description="The scene as it is over several seeds: robots that moved "
                           "and mission time, as Section 4 reports them.")
    stats.add_argument("scene", type=Path)
    stats.add_argument("--seeds", type=int, default=20, help="runs, seeds scene.seed + 0..N-1 (default 20)")
    stats.add_argument("--policy", choices=(*POLICIES, "all"), help="frontier policy (default: the scene's)")
    stats.set_defaults(func=_stats)


def _policies(args: argparse.Namespace, scene) -> tuple[str, ...]:
    if args.seeds < 1:
        raise InputError("--seeds", "", f"must be >= 1, got {args.seeds}")
    return POLICIES if args.policy == "all" else (args.policy or scene.policy.frontier,)


def _estimate(args: argparse.Namespace) -> int:
    from uwcover.analysis.estimate import HEADER, estimate
    from uwcover.pipeline import load

    scene = load(args.scene)
    policies = _policies(args, scene)
    print(f"{scene.name}: robots dropped until no frontierPoint is left, obstacles removed "
          f"(Section 4.1)")
    print(HEADER)
    for policy in policies:
        result = estimate(scene, args.seeds, policy, progress=progress(policy))
        print(result.row() + (f"  ({result.exhausted} runs ran out of robots)" if result.exhausted else ""))
    return 0


def _stats(args: argparse.Namespace) -> int:
    from uwcover.analysis.stats import STATS_HEADER, seed_stats
    from uwcover.pipeline import load

    scene = load(args.scene)
    policies = _policies(args, scene)
    print(f"{scene.name}: robots that moved and mission time (simulated) per run")
    print(STATS_HEADER)
    for policy in policies:
        print(seed_stats(scene, args.seeds, policy, progress=progress(policy)).row())
    return 0


def progress(label: str):
    """Runs done, on one stderr line that rewrites itself; nothing when stderr is no terminal."""
    if not sys.stderr.isatty():
        return None

    def show(done: int, total: int) -> None:
        end = "\r" if done < total else "\r" + " " * 40 + "\r"
        print(f"{label}: run {done}/{total}", end=end, file=sys.stderr, flush=True)

    return show
