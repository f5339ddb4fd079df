"""``uwcover estimate`` (Section 4.1) and ``uwcover stats`` (Section 4): figures over seeds,
run as small sweeps (in this process, or on a cluster); ``uwcover report``: tables and
figures from a sweep's Parquet file."""
from __future__ import annotations

import argparse
import json

from uwcover.cli.sweep import add_cluster_flags, guarded, refuse_overwriting_inputs, where
from uwcover.errors import InputError, echo, path_arg, progress_bar
from uwcover.scene import POLICIES


def add_parsers(sub) -> None:
    est = sub.add_parser("estimate", help="estimate the robots a workspace needs (Section 4.1)",
                         description="Robots dropped until no frontierPoint is left, with every "
                         "obstacle removed and an unlimited supply, over several seeds (Section 4.1).")
    _study_flags(est)
    est.add_argument("--resolution", type=float, metavar="H",
                     help="check grid [m] of the planned placement and its verification "
                     "(default 2 m, coarser for sides over 200 m but never above a quarter of the "
                     "smallest r_dc; a coarser H is refused, as verify refuses it)")
    est.add_argument("--no-plan", action="store_true",
                     help="skip the planned placement (print the volume bounds only)")
    est.add_argument("--no-fit", action="store_true",
                     help="plan by greedy set cover alone, without the continuous fit that "
                     "saves robots in open water (about 85 s on the paper's box)")
    est.set_defaults(func=guarded(_estimate))

    stats = sub.add_parser("stats", help="robots moved and mission time over seeds (Section 4)",
                           description="The scene as it is over several seeds: robots that moved "
                           "and mission time, as Section 4 reports them.")
    _study_flags(stats)
    stats.set_defaults(func=guarded(_stats))

    rep = sub.add_parser("report", help="markdown tables and PNG figures from sweep results",
                         description="Markdown tables and PNG figures from a sweep's Parquet file "
                         "alone: robots against policy, holes against noise, verified share "
                         "against failures, localization error against hops.")
    rep.add_argument("results", type=path_arg, help="results file (Parquet) of uwcover sweep")
    rep.add_argument("-o", "--out", type=path_arg, required=True, help="output folder")
    rep.set_defaults(func=guarded(_report))


def _study_flags(p) -> None:
    p.add_argument("scene", type=path_arg, help="scene TOML file, or the name of a bundled scene")
    p.add_argument("--seeds", type=int, default=20, help="runs, seeds scene.seed + 0..N-1 (default 20)")
    p.add_argument("--policy", choices=(*POLICIES, "all"), help="frontier policy (default: the scene's)")
    p.add_argument("--json", metavar="FILE", help="the figures and per-seed values as JSON ('-': stdout)")
    p.add_argument("--out", type=path_arg, metavar="FILE.parquet", help="every run's row (Parquet)")
    add_cluster_flags(p, default="this process")


def _policies(args: argparse.Namespace, scene) -> tuple[str, ...]:
    if args.seeds < 1:
        raise InputError("--seeds", "", f"must be >= 1, got {args.seeds}")
    return POLICIES if args.policy == "all" else (args.policy or scene.policy.frontier,)


def _run_study(args: argparse.Namespace, mode: str, label: str, before=None, side=None):
    """The study's rows; ``before(scene)`` checks the loaded scene before any run.

    ``side(executor)``: long tasks to run beside the seeds (:class:`~uwcover.sweep.execute.SideJob`
    by name, submitted before the seeds' tasks), whose last progress line the seeds' bar shows;
    once the seeds are done each has a bar of its own until it ends. Returns the scene, the
    rows and the side jobs' results by name."""
    from uwcover.errors import progress_bar
    from uwcover.pipeline import load
    from uwcover.sweep.studies import study

    from uwcover.cli import scene_path
    from uwcover.files import check_target, referenced_files, refuse_inputs

    scene = load(scene_path(args.scene))
    policies = _policies(args, scene)
    if before is not None:
        before(scene)
    inputs = [scene.path, *referenced_files(scene).values()]
    for flag, out in (("--json", args.json), ("--out", args.out)):
        if out is not None:
            check_target(out, flag)
            refuse_inputs(out, inputs, flag)
    store = None
    if args.out is not None:
        from uwcover.sweep.store import ResultStore

        store = ResultStore(args.out, metadata={"study": label})
    executor = where(args, default_local=False)
    done = {}
    try:
        jobs = side(executor) if side is not None else {}
        with progress_bar(f"{label}: seeds", args.seeds * len(policies), counts=True) as bar:
            rows = study(scene, args.seeds, policies, mode=mode, where=executor,
                         on_rows=store.write if store else None, progress=_with_side(bar, jobs))
        for name, job in jobs.items():
            done[name] = _wait(job, name)
    except KeyboardInterrupt:  # Ctrl-C or SIGTERM: the workers' tasks in flight are lost anyway
        executor.close(now=True)
        executor = None
        raise
    finally:
        if executor is not None:
            executor.close()
    if store is not None:
        store.finish()
    return scene, rows, done


#: Seconds between two looks at a side job's progress (one call to the scheduler each).
SIDE_POLL_S = 0.25


def _with_side(bar, jobs: dict):
    """The seeds' bar callback: rows counted as :meth:`~uwcover.errors.Bar.rows` counts them,
    and the side jobs' last progress lines beside the label."""
    import time

    if not jobs:
        return bar.rows
    seen = {"t": 0.0, "line": ""}

    def progress(rows: list[dict]) -> None:
        bar.failed += sum(r.get("error") is not None for r in rows)
        now = time.monotonic()
        if bar.on and now - seen["t"] >= SIDE_POLL_S:
            seen["t"] = now
            lines = [f"{name}: {job.status() or 'started'}" if not job.done() else f"{name}: done"
                     for name, job in jobs.items()]
            seen["line"] = "; ".join(lines)
        failed = f" ({bar.failed} failed)" if bar.failed else ""
        total = bar.total
        bar.update(bar.done + len(rows), description=f"{bar.label}{failed} | {seen['line']}",
                   force=total is not None and bar.done + len(rows) >= total)

    return progress


def _wait(job, name: str):
    """A side job's result, or the exception it raised (for the caller to meet in its own
    words), with a bar of its status lines while it runs."""
    import time

    with progress_bar(name) as bar:
        while not job.done():
            if bar.on:
                line = job.status()
                if line:
                    bar.text(line)
            time.sleep(SIDE_POLL_S)
        try:
            return job.result()
        except Exception as err:  # noqa: BLE001 - handed back, raised where it is understood
            return err


def _emit_json(args, doc: dict) -> None:
    from uwcover.files import write_text

    write_text(args.json, json.dumps(doc, indent=1, allow_nan=False) + "\n")


def _estimate(args: argparse.Namespace) -> int:
    import dataclasses

    from uwcover.analysis.estimate import HEADER, PAPER_ROBOTS, estimate_from_rows, open_scene
    from uwcover.analysis.limits import limits
    from uwcover.analysis.planned import PlanTooLarge

    from uwcover.analysis.limits import default_resolution
    from uwcover_verify.resolution import coarse_limit, fleet_radii, refuse_coarse

    if args.resolution is not None and not (args.resolution > 0 and args.resolution < float("inf")):
        raise InputError("--resolution", "", f"must be a positive number of metres, got {args.resolution:g}")

    def fine_enough(scene) -> None:
        # The planned placement gets a verdict: the rule of `verify`, before any run (a grid
        # too fine is the planner's to refuse, in its own words).
        if args.resolution is not None:
            refuse_coarse("--resolution", "", args.resolution, fleet_radii(open_scene(scene)), escape=None)

    cases: dict[str, tuple] = {}

    def checked(scene) -> None:
        fine_enough(scene)
        # The estimate's own workspace (obstacles removed, supply unlimited), and, when the
        # scene has obstacles, the same fleet with them known to the planner.
        both = [("", open_scene(scene))]
        if scene.obstacles:
            both.append(("known", dataclasses.replace(open_scene(scene), obstacles=scene.obstacles)))
        for key, case in both:
            h = args.resolution
            if h is None:  # the default grid, made fine enough for the fleet where a site is large
                h = min(default_resolution(case), coarse_limit(fleet_radii(case)) or float("inf"))
            cases[key] = (case, h)

    def side(executor) -> dict:
        # On a cluster the planned placements are tasks of their own, started ahead of the
        # seeds (a plan is minutes, a seed a second): the client only waits for them.
        from uwcover.sweep.execute import OnDask
        from uwcover.sweep.studies import limits_task

        if args.no_plan or not isinstance(executor, OnDask):
            return {}
        return {_plan_label(key): executor.submit(limits_task, case, h, not args.no_fit, label="plan")
                for key, (case, h) in cases.items()}

    scene, rows, planned = _run_study(args, "estimate", "estimate", before=checked, side=side)
    results = [estimate_from_rows(r, policy) for policy, r in rows.items()]
    found = {}
    for key, (case, h) in cases.items():
        try:
            if _plan_label(key) in planned:   # made on the cluster, beside the seeds
                got = planned[_plan_label(key)]
                if isinstance(got, BaseException):
                    raise got
                found[key] = got
                continue
            with progress_bar(_plan_label(key)) as bar:
                found[key] = limits(case, resolution=h, planned=not args.no_plan,
                                    fit=not args.no_fit, progress=bar.text if bar.on else None)
        except PlanTooLarge as err:
            raise InputError(scene.path, "", f"{err}; run with --no-plan") from None
        except ValueError as err:  # a check grid the verifier refuses (too many voxels)
            raise InputError("--resolution", "", str(err)) from None
    paper = PAPER_ROBOTS.get(scene.name)
    if args.json != "-":  # stdout is the JSON's alone
        echo(f"{scene.name}: robots dropped until no frontierPoint is left, obstacles removed "
              f"(Section 4.1)")
        if paper is not None:
            echo(f"  {'paper (Section 4.1, Figure 4)':<34} {paper:>4}")
        for key, lim in found.items():
            indent = "  "
            if key == "known":
                echo(f"  with the scene's {len(scene.obstacles)} obstacles known:")
                indent = "    "
            for line in _limit_lines(lim, 34 - len(indent) + 2):
                echo(indent + line)
        echo(HEADER)
        for result in results:
            echo(result.row() + (f"  ({result.exhausted} runs ran out of robots)" if result.exhausted else ""))
    if args.json:
        doc = {"schema": "uwcover.estimate/1", "scene": scene.name, "scene_sha256": scene.sha256,
               "paper_robots": paper,
               "policies": [{"policy": e.policy, "seeds": list(e.seeds),
                             "robots_dropped": list(e.counts), "median": e.median,
                             "min": min(e.counts), "max": max(e.counts),
                             "mission_time_s": list(e.mission_times),
                             "exhausted": e.exhausted,
                             "covering_thickness": list(e.thickness),
                             "median_covering_thickness": e.median_thickness} for e in results],
               "obstacles_removed": found[""].to_json()}
        if "known" in found:
            doc["obstacles_known"] = found["known"].to_json()
        _emit_json(args, doc)
    return 0


def _plan_label(key: str) -> str:
    return "plan" + (" (obstacles known)" if key else "")


def _limit_lines(lim, width: int = 34) -> list[str]:
    """The bounds and the planned placement, one line each, for the estimate's table."""
    b = lim.bounds
    # Not exact: more than the obstacles' volume may have been taken off (overlaps, a mesh's
    # bounding box), so the free water is at least this and the bound still holds.
    free = f"{b.free.volume:,.0f} m^3 of free water" + ("" if b.free.exact else " (or more)")

    def count(k):
        return f"{'-' if k is None else k:>4}"

    lines = [f"{'ball-volume bound':<{width}} {count(b.ball)}   balls' volume >= {free}",
             f"{'BCC covering bound':<{width}} {count(b.bcc)}   {b.theta:.4f} x that (the thinnest "
             f"lattice covering; a reference)",
             f"{'link bound':<{width}} {count(b.linked)}   robots after a ship's first add their ball "
             f"less the lens with a host at link range"]
    if lim.planned is not None:
        p = lim.planned
        verdict = "PASS" if p.passed else "FAIL " + ",".join(p.failed_checks)
        left = p.placement.uncovered
        lines.append(f"{'planned placement (full map)':<{width}} {p.placement.robots:>4}   verifier "
                     f"{verdict} at {p.placement.resolution:g} m, covering thickness {p.thickness:.2f}"
                     + f", {p.placement.method}"
                     + (f"; {left:,} check points out of reach of its sites" if left else ""))
    return lines


def _stats(args: argparse.Namespace) -> int:
    from uwcover.analysis.stats import STATS_HEADER, stats_from_rows

    scene, rows, _ = _run_study(args, "deploy", "stats")
    results = [stats_from_rows(r, policy) for policy, r in rows.items()]
    if args.json != "-":
        echo(f"{scene.name}: robots that moved and mission time (simulated) per run")
        echo(STATS_HEADER)
        for result in results:
            echo(result.row())
    if args.json:
        _emit_json(args, {"schema": "uwcover.stats/1", "scene": scene.name, "scene_sha256": scene.sha256,
                          "policies": [{"policy": s.policy, "seeds": list(s.seeds),
                                        "robots_dropped": list(s.dropped), "robots_moved": list(s.moved),
                                        "mission_time_s": list(s.mission_times),
                                        "statuses": list(s.statuses)} for s in results]})
    return 0


def _report(args: argparse.Namespace) -> int:
    from pathlib import Path

    from uwcover.analysis.report import write_report
    from uwcover.sweep.store import read_results

    refuse_overwriting_inputs(args.out, args.results)
    rows, meta = read_results(args.results)
    for path in write_report(rows, args.out, name=Path(args.results).name, meta=meta, say=echo):
        echo(f"wrote {path}")
    return 0
