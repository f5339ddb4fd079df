"""The sweep file (TOML): base scenes and the axes to vary; every combination is one task.

::

    scenes = ["paper-open", "paper.toml"]          # a bundled scene by name, or a file
    [axes]
    seed = {count = 100}                            # or {start = 0, count = 100}, or a list
    policy = ["first", "random", "nearest_ship", "max_new_volume"]
    resolution = 2.0                                # a single value fixes a setting

A scene is a file relative to the sweep file, or, when no such file exists and the entry
names no folder, the bundled scene of that name (``"paper"``, as ``uwcover run paper``
reads it: :func:`uwcover.bundled.scene_file`). Axes are :data:`uwcover.sweep.task.SETTINGS`. Every value is checked against every base
scene the way the scene file's own key is (:meth:`~uwcover.scene.Scene.with_`), so a bad
value fails before any task runs, with one line naming the sweep file, the key and the
problem (:class:`~uwcover.errors.InputError`). The task count is checked against
:data:`MAX_TASKS` from the axes' sizes before any scene is read or any task built, and a
sweep that verifies refuses voxels coarser than a quarter of the smallest r_dc its scenes'
fleets carry (:mod:`verify.resolution`, the rule ``verify`` and ``uwcover run`` apply), so
no row can pass on a grid too coarse to see the holes.
"""
from __future__ import annotations

import itertools
import tomllib
from dataclasses import dataclass
from pathlib import Path

from uwcover.errors import InputError, read_bounded
from uwcover.sweep.task import MODES, SCENE_KEYS, SETTINGS, normalise, task_key

TOP_KEYS = {"name", "scenes", "axes"}
#: ``seeds`` is accepted for ``seed`` (a range of seeds reads better in the plural).
ALIASES = {"seeds": "seed"}
#: Tasks of one sweep: each is an engine run (seconds to minutes), so 100,000 is days of a
#: cluster; planning them takes about a second. Checked before any task is built.
MAX_TASKS = 100_000
#: The sweep file itself: reading stops one byte past this.
MAX_SWEEP_BYTES = 1 * 2**20


@dataclass(frozen=True)
class Sweep:
    """A parsed sweep file: its tasks in a fixed order (scene, then the axes as written)."""

    name: str
    path: Path
    scenes: tuple[Path, ...]
    axes: dict
    tasks: tuple[dict, ...]
    text: str = ""   # the sweep file as read (kept in the results' metadata)


def load_sweep(path: str | Path) -> Sweep:
    """Read and check the sweep file at ``path``; raises :class:`InputError`."""
    path = Path(path)
    raw = read_bounded(path, MAX_SWEEP_BYTES, "sweep file")
    try:
        text = raw.decode("utf-8-sig")
        data = tomllib.loads(text)
    except UnicodeDecodeError:
        raise InputError(path, "", "not a UTF-8 text file") from None
    except tomllib.TOMLDecodeError as err:
        raise InputError(path, "", f"TOML syntax error: {err}") from None
    return parse_sweep(data, path, text)


def scene_file(path: Path, entry: str, key: str) -> Path:
    """The scene file a sweep file's ``scenes`` entry names: the file relative to the sweep
    file, else the bundled scene of that name (an entry with a folder in it is a file
    alone); raises :class:`InputError` naming ``key`` when it is neither."""
    from uwcover import bundled

    file = path.parent / entry
    if file.is_file() or "/" in entry or "\\" in entry:
        if not file.is_file():
            raise InputError(path, key, f"no such scene file: {entry}")
        return file
    try:
        known = bundled.names()   # scenes alone: a bundled sweep is no scene
    except FileNotFoundError:     # an install without its scenes
        known = []
    if entry.removesuffix(".toml") in known:
        return bundled.resolve(entry)
    raise InputError(path, key, f"no such scene file: {entry}, and {bundled.UnknownScene(entry, known)}")


def parse_sweep(data: dict, path: Path, text: str = "") -> Sweep:
    from uwcover.pipeline import load

    for key in data:
        if key not in TOP_KEYS:
            raise InputError(path, key, f"unknown key (allowed: {', '.join(sorted(TOP_KEYS))})")
    name = data.get("name", path.name.split(".")[0])
    if not isinstance(name, str) or not name:
        raise InputError(path, "name", "must be a non-empty string")
    files = data.get("scenes")
    if files is None:
        raise InputError(path, "scenes", "missing (required): a list of scene files")
    if isinstance(files, str):
        files = [files]
    if not isinstance(files, list) or not files or not all(isinstance(f, str) and f for f in files):
        raise InputError(path, "scenes", "must be a non-empty list of scene file paths")
    _refuse_too_many(path, len(files), data.get("axes", {}))
    scenes = []
    for k, f in enumerate(files):
        file = scene_file(path, f, f"scenes[{k}]")
        try:
            scenes.append((f, file.resolve(), load(file)))
        except InputError as err:
            raise InputError(path, f"scenes[{k}]", f"{f}: {err.key + ': ' if err.key else ''}"
                             f"{err.problem}") from None
    axes_d = data.get("axes", {})
    if not isinstance(axes_d, dict):
        raise InputError(path, "axes", "must be a table of axis = value or [values]")
    axes = {}
    for key, raw in axes_d.items():
        name_ = ALIASES.get(key, key)
        if name_ not in SETTINGS:
            raise InputError(path, f"axes.{key}", f"unknown axis (allowed: "
                             f"{', '.join(sorted([*SETTINGS, *ALIASES]))})")
        if name_ in axes:
            raise InputError(path, f"axes.{key}", f"given twice (as {name_!r} too)")
        axes[name_] = _values(path, f"axes.{key}", name_, raw)
        for value_k, value in enumerate(axes[name_]):
            _check(path, f"axes.{key}" + (f"[{value_k}]" if isinstance(raw, list) else ""),
                   name_, value, [s for _, _, s in scenes])
    if True in axes.get("repair", []) and False in axes.get("verify", []):
        raise InputError(path, "axes.repair", "repair needs the verifier: drop verify = false")
    count = len(scenes)
    for values in axes.values():
        count *= len(values)
    if count > MAX_TASKS:
        raise InputError(path, "axes", f"{count:,} tasks; the limit is {MAX_TASKS:,}")
    _refuse_coarse(path, axes, axes_d, [s for _, _, s in scenes])
    tasks = []
    for label, file, scene in scenes:
        for combo in itertools.product(*axes.values()):
            task = {"label": label, "scene_file": str(file), "scene_sha256": scene.sha256,
                    **dict(zip(axes, combo))}
            if isinstance(task.get("seed"), dict):  # seed = {count = N}: the scene's seed + k
                task["seed"] = scene.seed + task["seed"]["offset"]
            task["key"] = task_key(task)
            tasks.append(task)
    return Sweep(name, path, tuple(f for _, f, _ in scenes), axes, tuple(tasks), text)


def _refuse_too_many(path: Path, scenes: int, axes_d) -> None:
    """The task count from the axes' sizes alone (``seed = {count = N}`` is N), before any
    scene is loaded or any value built: a billion seeds must not be listed to be refused."""
    if not isinstance(axes_d, dict):
        return  # refused with its own message once the axes are read
    count = scenes
    for raw in axes_d.values():
        if isinstance(raw, dict):
            n = raw.get("count")
            size = n if isinstance(n, int) and not isinstance(n, bool) and n > 0 else 1
        else:
            size = len(raw) if isinstance(raw, list) else 1
        count *= max(1, size)
        if count > MAX_TASKS:
            raise InputError(path, "axes", f"more than {MAX_TASKS:,} tasks ({scenes} scenes x the "
                             f"axes' values); the limit is {MAX_TASKS:,}")


def _refuse_coarse(path: Path, axes: dict, axes_d: dict, scenes) -> None:
    """A sweep that verifies refuses voxels too coarse for the smallest r_dc of a task's fleet,
    with the words of ``verify`` (``uwcover_verify.resolution``)."""
    from uwcover.sweep.task import DEFAULTS, with_robots_per_ship
    from uwcover_verify.resolution import CoarseResolution, coarse_problem, fleet_radii

    if True not in axes.get("verify", [DEFAULTS["verify"]]):
        return
    given = "resolution" in axes
    raw_key = next((k for k in axes_d if ALIASES.get(k, k) == "resolution"), "resolution")
    as_list = isinstance(axes_d.get(raw_key), list)
    for scene in scenes:
        fleets = [scene] if "robots_per_ship" not in axes else             [with_robots_per_ship(scene, n) for n in axes["robots_per_ship"]]
        radii = [r for fleet in fleets for r in fleet_radii(fleet)]
        for k, h in enumerate(axes.get("resolution", [DEFAULTS["resolution"]])):
            problem = coarse_problem(h, radii, flag="resolution =", escape=None)
            if problem is None:
                continue
            key = f"axes.{raw_key}" + (f"[{k}]" if as_list else "") if given else "axes"
            if not given:
                problem = f"the default resolution, {problem}; or verify = false"
            raise CoarseResolution(path, key, f"{problem} (scene {scene.name})")


def _values(path: Path, key: str, name: str, raw) -> list:
    if name == "seed" and isinstance(raw, dict):
        unknown = set(raw) - {"start", "count"}
        if unknown:
            raise InputError(path, f"{key}.{sorted(unknown)[0]}", "unknown key (allowed: start, count)")
        count = raw.get("count")
        if isinstance(count, bool) or not isinstance(count, int) or count < 1:
            raise InputError(path, f"{key}.count", f"must be an integer >= 1, got {count!r}")
        if count > MAX_TASKS:
            raise InputError(path, f"{key}.count", f"{count:,} seeds; the limit is {MAX_TASKS:,} tasks")
        start = raw.get("start")
        if start is None:
            return [{"offset": k} for k in range(count)]  # scene.seed + k, as `uwcover stats`
        if isinstance(start, bool) or not isinstance(start, int) or start < 0:
            raise InputError(path, f"{key}.start", f"must be an integer >= 0, got {start!r}")
        return list(range(start, start + count))
    values = raw if isinstance(raw, list) else [raw]
    if not values:
        raise InputError(path, key, "empty axis: give at least one value")
    out = []
    for k, v in enumerate(values):
        try:
            out.append(normalise(name, v))
        except ValueError as err:
            raise InputError(path, f"{key}[{k}]" if isinstance(raw, list) else key, str(err)) from None
    if len(set(map(repr, out))) != len(out):
        raise InputError(path, key, "a value is given twice")
    return out


def _check(path: Path, key: str, name: str, value, scenes) -> None:
    """``value`` is fine for setting ``name`` on every base scene, or InputError."""
    if isinstance(value, dict):  # seed offset
        return
    if name == "mode" and value not in MODES:
        raise InputError(path, key, f"must be one of {', '.join(MODES)}, got {value!r}")
    if name == "resolution" and not value > 0:
        raise InputError(path, key, f"must be > 0 [m], got {value!r}")
    if name == "robots_per_ship" and value < 1:
        raise InputError(path, key, f"must be >= 1, got {value!r}")
    for scene in scenes:
        try:
            if name in SCENE_KEYS:
                from uwcover.sweep.task import with_settings

                with_settings(scene, {name: value})
            elif name == "robots_per_ship":
                from uwcover.sweep.task import with_robots_per_ship

                with_robots_per_ship(scene, value)
        except InputError as err:
            raise InputError(path, key, f"{err.problem} (scene {scene.name}, key {err.key})") from None
