"""Unobservable water on the seabed: the search alone against the search and the box pairs.

Verifies one deployment of a scene twice in one process: once with the search for observers
alone at a budget of ``--search-rays`` (the proof by box pairs off), once as the verifier
runs by default (the search to ``verify.sight.OBSERVE_RAYS``, then ``verify.occlusion``).
Prints, for each, the voxels asked, shown unobservable and not shown, the rays and queries,
and the observability step's time; then the ratio of the times. The deployment is made by
``pipeline.deploy`` (the default run: 2 to 3 minutes on the seabed) unless ``--deployment``
names a ``deployment.json``.

``--rounds``: instead, the default run twice, with the memo of decided voxels the run keeps
over its repair rounds (``verify.check(..., observed=)``) and without it; prints each
verification's time, the run's total and its failing line-of-sight volume.

``--profile N``: also profile the default check (cProfile, CPU time) and print its N
functions of most own time.

    python bench/occlusion.py scenes/seabed.toml --seed 1
    python bench/occlusion.py scenes/seabed.toml --seed 1 --rounds
    python bench/occlusion.py scenes/seabed.toml --seed 1 --profile 25
"""
from __future__ import annotations

import argparse
import cProfile
import pstats
import time

from uwcover import pipeline
from uwcover.deployment import read
from uwcover.scene import load_scene
import uwcover_verify as verify
from uwcover_verify import occlusion, sight


def _row(name: str, v, seconds: float) -> None:
    o = v.observability
    print(f"{name:<22} asked {o['candidate_voxels']:>6}  unobservable {o['voxels']:>6} "
          f"({o['volume_m3']:,.1f} m^3)  not shown {o['not_shown_voxels']:>6}  rays {o['rays_cast']:>10,}  "
          f"proof queries {o.get('proof_queries', 0):>11,}  observability {v.timings['observability_s']:.1f} s "
          f"(check {seconds:.1f} s)  {'PASS' if v.passed else 'FAIL'}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scene")
    ap.add_argument("--seed", type=int, default=None)
    ap.add_argument("--deployment", default=None, help="a deployment.json to verify instead of a new run")
    ap.add_argument("--search-rays", type=float, default=1e7, help="the search's budget when alone")
    ap.add_argument("--rounds", action="store_true", help="the run with and without the memo over its rounds")
    ap.add_argument("--profile", type=int, default=0, metavar="N",
                    help="profile the default check and print its N functions of most own time")
    a = ap.parse_args()
    scene = load_scene(a.scene)
    if a.seed is not None:
        scene = scene.with_(seed=a.seed)
    if a.rounds:
        _rounds(scene)
        return
    dep = read(a.deployment) if a.deployment else pipeline.deploy(scene).deployment
    rays, queries = sight.OBSERVE_RAYS, occlusion.PROOF_QUERIES
    times = {}
    for name, r, q in (("search alone", int(a.search_rays), 0), ("search + box pairs", rays, queries)):
        sight.OBSERVE_RAYS, occlusion.PROOF_QUERIES = r, q
        prof = cProfile.Profile(time.process_time) if a.profile and q else None
        t0 = time.perf_counter()
        if prof is not None:
            prof.enable()
        v = verify.check(dep, scene, resolution=1.0)
        if prof is not None:
            prof.disable()
        times[name] = v.timings["observability_s"]
        _row(name, v, time.perf_counter() - t0)
        if prof is not None:
            pstats.Stats(prof).sort_stats("tottime").print_stats(a.profile)
    sight.OBSERVE_RAYS, occlusion.PROOF_QUERIES = rays, queries
    print(f"observability time, box pairs / search alone: {times['search + box pairs'] / times['search alone']:.2f}")


def _rounds(scene) -> None:
    check = verify.check
    totals = {}
    for name, memo in (("with the memo", True), ("without", False)):
        times: list[str] = []
        if not memo:
            verify.check = lambda *args, observed=None, **kw: check(*args, **kw)  # type: ignore[assignment]
        try:
            t0 = time.perf_counter()
            r = pipeline.deploy(scene, log=lambda m: times.append(m.split()[2]) if m.startswith("verified in") else None)
            totals[name] = time.perf_counter() - t0
        finally:
            verify.check = check
        left = pipeline.failing_volume(r.verdict, True)
        print(f"{name:<14} verifications {' '.join(t + ' s' for t in times)}  run {totals[name]:.1f} s  "
              f"({r.stopped}; {left:,.1f} m^3 of failing line-of-sight holes)")
    print(f"run time, with / without the memo: {totals['with the memo'] / totals['without']:.2f}")


if __name__ == "__main__":
    main()
