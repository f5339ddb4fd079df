"""``uwcover estimate`` (Section 4.1) and ``uwcover stats`` (Section 4) as small sweeps:
one task a seed (``scene.seed + k``) and policy, run in this process or on a cluster, the
rows summarised by :mod:`uwcover.analysis`. Same seeds and same engine as a loop of runs,
so the same numbers. On a cluster, the estimate's planned placement is one more task
(:func:`limits_task`), started ahead of the seeds and kept in the disk cache of
:mod:`uwcover.cache` by the worker that makes it."""
from __future__ import annotations

from pathlib import Path

from uwcover.analysis.estimate import Estimate, estimate_from_rows
from uwcover.analysis.stats import SeedStats, stats_from_rows
from uwcover.scene import Scene
from uwcover.sweep import task as task_mod
from uwcover.sweep.execute import poster, run_tasks


def seed_tasks(scene: Scene, seeds: int, policies: tuple[str | None, ...], *, mode: str = "deploy",
               verify: bool = False, resolution: float | None = None) -> list[dict]:
    """One task per policy and seed (``scene.seed .. scene.seed + seeds - 1``) on the file
    ``scene`` was read from; ``policy`` ``None`` keeps the scene's. With ``verify``, voxels
    (``resolution``, default 1 m) coarser than a quarter of the fleet's smallest r_dc are
    refused (:class:`~uwcover_verify.resolution.CoarseResolution`) before any task."""
    if scene.path is None:
        raise ValueError("the scene must come from a file (uwcover.load_scene)")
    if verify:  # refused here, before any run, as run_task would refuse every task
        from uwcover.analysis.estimate import open_scene
        from uwcover_verify.resolution import fleet_radii, refuse_coarse

        fleet = open_scene(scene) if mode == "estimate" else scene
        refuse_coarse(str(scene.path), "", task_mod.DEFAULTS["resolution"] if resolution is None
                      else float(resolution), fleet_radii(fleet), flag="resolution", escape=None)
    file = str(Path(scene.path).resolve())
    task_mod._SCENES.setdefault((file, scene.sha256), scene)  # loaded already, in this process
    tasks = []
    for policy in policies:
        for k in range(seeds):
            t = {"label": Path(scene.path).name, "scene_file": file, "scene_sha256": scene.sha256,
                 "mode": mode, "seed": scene.seed + k, "verify": verify}
            if policy is not None:
                t["policy"] = policy
            if resolution is not None:
                t["resolution"] = float(resolution)
            t["key"] = task_mod.task_key(t)
            tasks.append(t)
    return tasks


def study(scene: Scene, seeds: int, policies: tuple[str | None, ...], *, mode: str = "deploy",
          where=None, on_rows=None, progress=None) -> dict[str, list[dict]]:
    """Run every policy's seeds as one sweep; the rows of each policy, in seed order.
    Raises ``RuntimeError`` naming the run when one failed (a study's figures need them all)."""
    tasks = seed_tasks(scene, seeds, policies, mode=mode)
    rows = run_tasks(tasks, where, on_rows=on_rows, progress=progress)
    out: dict[str, list[dict]] = {}
    for t, r in zip(tasks, rows, strict=True):
        if r.get("error"):
            raise RuntimeError(f"{t['label']} seed {t['seed']}: {r['error']}")
        out.setdefault(t.get("policy", scene.policy.frontier), []).append(r)
    return out


def estimate(scene: Scene, seeds: int = 20, policy: str | None = None, **run) -> Estimate:
    """Section 4.1's robot count over ``seeds`` runs of ``scene`` with its obstacles removed
    and an unlimited supply (:func:`uwcover.analysis.estimate.open_scene`). ``run``:
    ``where`` (an executor), ``on_rows``, ``progress`` as :func:`~.execute.run_tasks`."""
    ((name, rows),) = study(scene, seeds, (policy,), mode="estimate", **run).items()
    return estimate_from_rows(rows, name)


def seed_stats(scene: Scene, seeds: int = 20, policy: str | None = None, **run) -> SeedStats:
    """Section 4's figures over ``seeds`` runs of ``scene`` as it is."""
    ((name, rows),) = study(scene, seeds, (policy,), **run).items()
    return stats_from_rows(rows, name)


def limits_task(case: Scene, resolution: float, fit: bool, topic: str | None = None):
    """:func:`uwcover.analysis.limits.limits` of ``case`` with its planned placement, checked
    at ``resolution`` [m], as a task of a cluster (:meth:`~.execute.OnDask.submit`): the plan
    comes from the worker's disk cache when it has it, and its progress lines go to the
    client under ``topic``. Raises what ``limits`` raises."""
    from uwcover.analysis.limits import limits

    return limits(case, resolution=resolution, planned=True, fit=fit, progress=poster(topic))
