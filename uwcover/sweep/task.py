"""One task of a sweep: a scene file and the settings that change it -> one row.

A task is a plain ``dict`` (it travels to Dask workers): ``scene_file`` (absolute path),
``scene_sha256`` (the file's hash when the sweep was planned), ``label`` (the path as the
sweep file wrote it) and the settings of :data:`SETTINGS` that the sweep varies or fixes.
:func:`run_task` never raises: an error becomes the row's ``error`` column, and a task that
verifies on voxels coarser than a quarter of its fleet's smallest r_dc is such an error (its
``passed`` stays null), whoever built the task.
"""
from __future__ import annotations

import copy
import hashlib
import json
import os
import socket
import time
import traceback
from pathlib import Path

#: Settings a task may set, with their type: the sweep file's axes.
#: ``mode``: ``deploy`` (the scene as it is) or ``estimate`` (Section 4.1: obstacles removed,
#: a supply no ship exhausts). ``verify``/``repair``/``resolution`` go to ``pipeline.deploy``.
SETTINGS = {
    "mode": str, "seed": int, "policy": str, "margin": float, "scheme": str, "steps": int,
    "q": int, "placement_sigma": float, "bearing_sigma_deg": float, "range_sigma": float,
    "depth_sigma": float, "elevation_sigma_deg": float, "robots_per_ship": int, "breaks": int,
    "verify": bool, "repair": bool, "resolution": float,
}
MODES = ("deploy", "estimate")
#: Setting -> the scene key ``Scene.with_`` changes (the others are not scene keys).
SCENE_KEYS = {
    "seed": "seed", "policy": "policy.frontier", "margin": "policy.margin",
    "scheme": "sensing.scheme", "steps": "sensing.steps", "q": "sensing.q",
    "placement_sigma": "noise.placement_sigma", "bearing_sigma_deg": "noise.bearing_sigma_deg",
    "range_sigma": "noise.range_sigma", "depth_sigma": "noise.depth_sigma",
    "elevation_sigma_deg": "noise.elevation_sigma_deg", "breaks": "faults.break",
}
DEFAULTS = {"mode": "deploy", "verify": True, "repair": False, "resolution": 1.0}

#: Every row's columns and their types, in order (the Parquet schema; see :mod:`.store`).
#: ``str``/``int``/``float``/``bool``, or ``list`` (its items: :data:`LIST_ITEMS`); any may be
#: null (an error row has settings only).
COLUMNS: dict[str, type] = {
    "key": str, "scene": str, "scene_file": str, "scene_sha256": str, "mode": str,
    "seed": int, "policy": str, "margin": float, "scheme": str, "steps": int, "q": int,
    "placement_sigma": float, "bearing_sigma_deg": float, "range_sigma": float,
    "depth_sigma": float, "elevation_sigma_deg": float,  # null: the paper's USBL, no elevation
    "robots_per_ship": int, "robots_carried": int, "obstacles": int,
    "breaks": int, "verify": bool, "repair": bool, "resolution": float,
    # what the engine made
    "status": str, "frontier_left": int, "robots_dropped": int, "robots_placed": int,
    "robots_moved": int, "robots_broken": int, "exhausted": bool, "mission_time_s": float,
    "covering_thickness": float,  # sum of vol(ball ∩ box) / vol(box), uwcover.analysis.thickness
    "pings_total": int, "pings_neighbor": int, "pings_broadcast": int, "pings_report": int,
    "pings_repair": int, "reports_lost": int, "repair_rounds": int, "repair_robots_sent": int,
    # what the verifier found (null when not verified)
    "passed": bool, "failed_checks": list,  # the enforced checks that failed, by name
    "covered_fraction": float, "hole_volume_m3": float, "hole_count": int,
    "reachable_hole_volume_m3": float,
    "los_covered_fraction": float, "los_hole_volume_m3": float, "los_hole_count": int,
    "los_reachable_hole_volume_m3": float,
    "downlink_ok": bool, "downlink_failing": int, "uplink_ok": bool, "uplink_failing": int,
    "symmetric_ok": bool, "symmetric_failing": int, "max_hops": int,
    "loc_mean_m": float, "loc_rms_m": float, "loc_max_m": float,
    "loc_by_hops": list,  # one item a hop count (HOPS_FIELDS), fewest hops first
    # how it ran
    "engine_s": float, "verify_s": float, "task_s": float, "engine_version": str,
    "worker": str, "error": str,
}


#: The localization figures of the robots at one hop count from a ship's first robot.
HOPS_FIELDS: dict[str, type] = {"hops": int, "robots": int, "mean_m": float, "rms_m": float,
                                "median_m": float, "max_m": float}
#: The items of the list columns: a str, or a record of these fields.
LIST_ITEMS: dict[str, type | dict[str, type]] = {"failed_checks": str, "loc_by_hops": HOPS_FIELDS}

_M, _S, _DEG, _M3, _ONE = "m", "s", "deg", "m^3", "1"
#: The unit of each column that has one (and of the list items' fields), as the Parquet
#: file's field metadata says it (``b"unit"``); "1": a fraction or ratio.
UNITS: dict[str, str] = {
    "margin": _M, "placement_sigma": _M, "bearing_sigma_deg": _DEG, "range_sigma": _M,
    "depth_sigma": _M, "elevation_sigma_deg": _DEG, "resolution": _M, "mission_time_s": _S,
    "covering_thickness": _ONE, "covered_fraction": _ONE, "hole_volume_m3": _M3,
    "reachable_hole_volume_m3": _M3, "los_covered_fraction": _ONE, "los_hole_volume_m3": _M3,
    "los_reachable_hole_volume_m3": _M3, "loc_mean_m": _M, "loc_rms_m": _M, "loc_max_m": _M,
    "mean_m": _M, "rms_m": _M, "median_m": _M, "max_m": _M,
    "engine_s": _S, "verify_s": _S, "task_s": _S,
}


def task_key(task: dict) -> str:
    """A stable hash of what the task asks for: the scene (as written and its bytes' hash)
    and its settings; the same on every machine, so a resumed sweep finds its rows."""
    ident = {"scene": task["label"], "scene_sha256": task["scene_sha256"],
             **{k: task[k] for k in sorted(SETTINGS) if k in task}}
    text = json.dumps(ident, sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode()).hexdigest()[:32]


def normalise(name: str, value):
    """``value`` as the setting ``name``'s type (TOML gives ``3`` for ``3.0``); raises
    ``ValueError`` when it has the wrong type."""
    kind = SETTINGS[name]
    if kind is bool:
        if not isinstance(value, bool):
            raise ValueError(f"must be true or false, got {value!r}")
        return value
    if kind is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ValueError(f"must be an integer, got {value!r}")
        return value
    if kind is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ValueError(f"must be a number, got {value!r}")
        return float(value)
    if not isinstance(value, str):
        raise ValueError(f"must be a string, got {value!r}")
    return value


# -- scenes, once per process --------------------------------------------------------------

_SCENES: dict[tuple[str, str], object] = {}


def base_scene(path: str, sha256: str):
    """The scene file at ``path``, loaded and checked once per process; refuses a file whose
    bytes changed since the sweep was planned (its rows would not be the sweep's)."""
    cached = _SCENES.get((path, sha256))
    if cached is None:
        from uwcover.errors import InputError
        from uwcover.pipeline import load

        cached = load(path)
        if sha256 and cached.sha256 != sha256:
            raise InputError(path, "", "the scene file changed since the sweep started")
        _SCENES[(path, sha256)] = cached
    return cached


def with_robots_per_ship(scene, count: int):
    """``scene`` with every ship carrying ``count`` robots (its manifest repeats, as in the
    file), validated like the file."""
    from uwcover.scene import parse_scene

    data = copy.deepcopy(scene.source)
    for ship in data.get("ships", []):
        ship["robots"] = count
    return parse_scene(data, path=scene.path or "<scene>", sha256=scene.sha256)


def with_settings(scene, settings: dict):
    """``scene`` with the scene keys among ``settings`` (:data:`SCENE_KEYS`) changed.

    A ``scheme`` setting also drops the other scheme's count from the base scene unless the
    settings give it: ``steps = 36`` in a rotation scene file says nothing about a Fibonacci
    run, which reads ``q`` (and the scene format refuses ``steps`` beside ``fibonacci``)."""
    changes = {SCENE_KEYS[k]: settings[k] for k in SCENE_KEYS if k in settings}
    if not changes:
        return scene
    scheme = settings.get("scheme")
    sensing = (scene.source or {}).get("sensing")
    unused = "q" if scheme == "rotation" else "steps"
    if scheme is not None and unused not in settings and isinstance(sensing, dict) and unused in sensing:
        from uwcover.scene import parse_scene

        data = copy.deepcopy(scene.source)
        del data["sensing"][unused]
        scene = parse_scene(data, path=scene.path or "<scene>", sha256=scene.sha256)
    return scene.with_(**changes)


def task_scene(task: dict):
    """The scene a task runs: the base scene with the task's settings applied."""
    scene = with_settings(base_scene(task["scene_file"], task["scene_sha256"]), task)
    if "robots_per_ship" in task:
        scene = with_robots_per_ship(scene, task["robots_per_ship"])
    if task.get("mode", "deploy") == "estimate":
        from uwcover.analysis.estimate import open_scene

        scene = open_scene(scene)
    return scene


# -- the task ------------------------------------------------------------------------------

def run_task(task: dict) -> dict:
    """Run one task (engine, then the verifier and repair as its settings say) and return
    its row (:data:`COLUMNS`). Never raises: an error is the row's ``error`` text."""
    t0 = time.perf_counter()
    row = settings_row(task)
    try:
        from uwcover.pipeline import deploy

        scene = task_scene(task)
        row.update(scene_columns(scene, task))
        opts = {k: task.get(k, DEFAULTS[k]) for k in ("verify", "repair", "resolution")}
        if opts["verify"]:  # a verdict on voxels too coarse to see the holes is no verdict
            from uwcover_verify.resolution import fleet_radii, refuse_coarse

            refuse_coarse(task["label"], "resolution", opts["resolution"], fleet_radii(scene),
                          flag="resolution =", escape=None)
        result = deploy(scene, **opts)
        row.update(result_columns(result))
    except Exception as err:  # a task that fails is a row, never a lost sweep
        last = traceback.extract_tb(err.__traceback__)[-1:]
        where = f" (at {Path(last[0].filename).name}:{last[0].lineno})" if last else ""
        row["error"] = f"{type(err).__name__}: {err}{where}"
    row["task_s"] = time.perf_counter() - t0
    return row


def settings_row(task: dict) -> dict:
    """A row with only the task's identity and settings filled in."""
    from uwcover._version import __version__

    row = dict.fromkeys(COLUMNS)
    row.update({k: task[k] for k in SETTINGS if k in task})
    for k, v in DEFAULTS.items():
        if row[k] is None:
            row[k] = v
    row.update(key=task_key(task), scene_file=task["label"], scene_sha256=task["scene_sha256"],
               engine_version=__version__, worker=f"{socket.gethostname()}:{os.getpid()}")
    return row


def scene_columns(scene, task: dict) -> dict:
    """The settings as the scene in effect has them (also those the sweep did not vary)."""
    return {
        "scene": scene.name, "seed": scene.seed, "policy": scene.policy.frontier,
        "margin": float(scene.policy.margin), "scheme": scene.sensing.scheme,
        "steps": scene.sensing.steps, "q": scene.sensing.q,
        "placement_sigma": float(scene.noise.placement_sigma),
        "bearing_sigma_deg": float(scene.noise.bearing_sigma_deg),
        "range_sigma": float(scene.noise.range_sigma), "depth_sigma": float(scene.noise.depth_sigma),
        "elevation_sigma_deg": None if scene.noise.elevation_sigma_deg is None
        else float(scene.noise.elevation_sigma_deg),
        "robots_per_ship": task.get("robots_per_ship"), "robots_carried": scene.robot_count,
        "obstacles": len(scene.obstacles), "breaks": scene.faults.break_count,
    }


def result_columns(result) -> dict:
    """The row's figures from a :class:`~uwcover.pipeline.RunResult`."""
    from uwcover.analysis.thickness import covering_thickness

    dep = result.deployment
    pings = dep.pings or {}
    ws = result.scene.workspace
    row = {
        "status": dep.status, "frontier_left": dep.frontier_left,
        "robots_dropped": sum(s.dropped for s in dep.ships),
        "robots_placed": sum(r.status == "placed" for r in dep.robots),
        # as Section 4 counts them (and `uwcover stats` always has): robots with a host
        "robots_moved": sum(1 for r in dep.robots if r.host is not None),
        "robots_broken": sum(r.status == "broken" for r in dep.robots),
        "exhausted": dep.status == "out_of_robots",
        "mission_time_s": float(dep.mission_time_s or 0.0),
        "covering_thickness": covering_thickness(dep.positions(), dep.radii(), ws.min, ws.max),
        **{f"pings_{k}": int(pings.get(k, 0)) for k in ("total", "neighbor", "broadcast", "report", "repair")},
        "reports_lost": dep.reports_lost,
        "repair_rounds": len(result.rounds),
        "repair_robots_sent": sum(r.robots_sent for r in result.rounds),
        "engine_s": result.engine_s, "verify_s": result.verify_s,
    }
    if result.verdict is not None:
        row.update(verdict_columns(result.verdict.to_json()))
    return row


def verdict_columns(v: dict) -> dict:
    """The row's verifier figures from a verdict's JSON (``verdict.to_json()``)."""
    checks = v.get("checks", {})

    def fig(check: str, name: str):
        return checks.get(check, {}).get("figures", {}).get(name)

    def ok(check: str):
        status = checks.get(check, {}).get("status")
        return None if status is None else status == "pass"

    by_hops = fig("localization", "by_hops")
    return {
        "passed": bool(v.get("passed")), "failed_checks": list(v.get("failed", [])),
        "covered_fraction": fig("coverage", "covered_fraction"),
        "hole_volume_m3": fig("coverage", "hole_volume_m3"),
        "hole_count": fig("coverage", "hole_components"),
        "reachable_hole_volume_m3": fig("coverage", "reachable_hole_volume_m3"),
        "los_covered_fraction": fig("los_coverage", "covered_fraction"),
        "los_hole_volume_m3": fig("los_coverage", "hole_volume_m3"),
        "los_hole_count": fig("los_coverage", "hole_components"),
        "los_reachable_hole_volume_m3": fig("los_coverage", "reachable_hole_volume_m3"),
        "downlink_ok": ok("downlink"), "downlink_failing": fig("downlink", "failing"),
        "uplink_ok": ok("uplink"), "uplink_failing": fig("uplink", "failing"),
        "symmetric_ok": ok("symmetric"), "symmetric_failing": fig("symmetric", "failing"),
        "max_hops": fig("downlink", "max_hops"),
        "loc_mean_m": fig("localization", "mean_m"), "loc_rms_m": fig("localization", "rms_m"),
        "loc_max_m": fig("localization", "max_m"),
        "loc_by_hops": None if by_hops is None else hops_items(by_hops),
    }


def hops_items(by_hops: dict) -> list[dict]:
    """The verifier's ``{"hops": {"robots": n, "mean_m": ..}}`` as the ``loc_by_hops`` list:
    one record of :data:`HOPS_FIELDS` a hop count, fewest hops first (a field it lacks: null)."""
    return [{"hops": int(h), **{k: f.get(k) for k in HOPS_FIELDS if k != "hops"}}
            for h, f in sorted(by_hops.items(), key=lambda kv: int(kv[0]))]
