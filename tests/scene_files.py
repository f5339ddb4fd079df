"""Scene files for the tests: a document to mutate, written as TOML, and the one-line error expected."""
from __future__ import annotations

import copy
import json
import math
from pathlib import Path

import pytest

from uwcover.scene import InputError


def toml_value(v) -> str:
    """One TOML value; tables become inline tables (so any nesting fits on one line)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)  # repr round-trips every float exactly
    if isinstance(v, str):
        return json.dumps(v)  # the strings used here are plain: JSON escapes are TOML escapes
    if isinstance(v, list):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{toml_key(k)} = {toml_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(v)


def toml_key(k: str) -> str:
    return k if k.replace("_", "").isalnum() else json.dumps(k)


def to_toml(doc: dict) -> str:
    """A document: scalars and inline values at the top, then [tables] and [[arrays]]."""
    lines, tables = [], []
    for k, v in doc.items():
        if isinstance(v, dict):
            tables.append(f"\n[{toml_key(k)}]")
            tables += [f"{toml_key(kk)} = {toml_value(vv)}" for kk, vv in v.items()]
        elif isinstance(v, list) and v and all(isinstance(x, dict) for x in v):
            for item in v:
                tables.append(f"\n[[{toml_key(k)}]]")
                tables += [f"{toml_key(kk)} = {toml_value(vv)}" for kk, vv in item.items()]
        else:
            lines.append(f"{toml_key(k)} = {toml_value(v)}")
    return "\n".join(lines + tables) + "\n"


def tiny_doc(name: str = "tiny", robots: int = 6, **extra) -> dict:
    """A 60 m cube with one ship at (30, 30, 0) carrying the paper's robots and a coarse
    sonar (12 rotation steps): the smallest scene that runs the whole pipeline in a blink.
    ``extra`` adds top-level keys (e.g. ``obstacles``)."""
    return {"name": name, "seed": 1,
            "workspace": {"min": [0.0, 0.0, 0.0], "max": [60.0, 60.0, 60.0]},
            "ships": [{"name": "p1", "position": [30.0, 30.0, 0.0], "robots": robots, "manifest": "paper"}],
            "sensing": {"steps": 12}, **extra}


def base_doc() -> dict:
    return {
        "name": "t",
        "workspace": {"min": [0.0, 0.0, 0.0], "max": [200.0, 200.0, 200.0]},
        "ships": [
            {"name": "a", "position": [50.0, 50.0, 0.0], "robots": 3, "manifest": "paper"},
            {"name": "b", "position": [150.0, 150.0, 0.0],
             "manifest": [{"r_dc": 60.0, "speed": 2.0}, {"r_d": 80.0, "r_c": 70.0, "speed": 1.0}]},
        ],
        "obstacles": [
            {"type": "sphere", "center": [100.0, 100.0, 100.0], "radius": 20.0},
            {"type": "box", "min": [10.0, 150.0, 150.0], "max": [40.0, 190.0, 200.0]},
            {"type": "cylinder", "center": [150.0, 40.0, 150.0], "radius": 10.0, "height": 60.0},
        ],
        "sensing": {"scheme": "rotation", "steps": 12},
        "noise": {"placement_sigma": 1.0},
        "policy": {"frontier": "first"},
        "delays": {"per_hop_s": 0.5},
        "faults": {"break": 1, "replace": True},
    }


def write(tmp_path: Path, doc_or_text, name: str = "scene.toml") -> Path:
    path = tmp_path / name
    path.write_text(doc_or_text if isinstance(doc_or_text, str) else to_toml(doc_or_text))
    return path


def expect_error(path: Path, key: str, word: str) -> InputError:
    """The scene at ``path`` is refused, by the format or by the geometry checks that
    :func:`uwcover.pipeline.load` adds, with one line naming the file and ``key``."""
    from uwcover.pipeline import load

    with pytest.raises(InputError) as info:
        load(path)
    err = info.value
    assert err.key == key, str(err)
    assert err.path == str(path)
    line = str(err)
    assert "\n" not in line
    assert line.startswith(f"{path}: {key}: " if key else f"{path}: ")
    assert word.lower() in err.problem.lower(), line
    return err


def mutate(doc: dict, dotted: str, value) -> dict:
    """Set ``a.b[2].c`` in a copy of ``doc`` (``value = DELETE`` removes it)."""
    doc = copy.deepcopy(doc)
    parts = dotted.replace("]", "").replace("[", ".").split(".")
    node = doc
    for p in parts[:-1]:
        node = node[int(p)] if p.isdigit() else node[p]
    last = parts[-1]
    if value is DELETE:
        del node[int(last) if last.isdigit() else last]
    elif last.isdigit():
        node[int(last)] = value
    else:
        node[last] = value
    return doc


class _Delete:
    # Test ids print it: a bare object()'s address differs in each xdist worker, and workers
    # that collect different ids refuse to run.
    def __repr__(self) -> str:
        return "DELETE"


DELETE = _Delete()


def with_obstacle(obstacle: dict, ships=None) -> dict:
    """:func:`base_doc` with ``obstacle`` as its only obstacle and, if given, the ships moved."""
    doc = base_doc()
    doc["obstacles"] = [obstacle]
    if ships is not None:
        for ship, pos in zip(doc["ships"], ships):
            ship["position"] = pos
    return doc
