"""uwcover/scene/load.py: reading scene TOML; every bad input is one InputError naming file, key and problem."""
from __future__ import annotations

import hashlib
import math
import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tests.scene_files import DELETE, base_doc, expect_error, mutate, to_toml, with_obstacle, write
from uwcover.scene import (
    POLICIES,
    Box,
    Cylinder,
    Delays,
    Faults,
    InputError,
    Noise,
    Policy,
    RobotSpec,
    Scene,
    Sensing,
    Ship,
    Sphere,
    Workspace,
    load_scene,
    paper_robot,
)


def test_base_scene_loads(tmp_path):
    scene = load_scene(write(tmp_path, base_doc()))
    assert scene.robot_count == 5
    assert [s.name for s in scene.ships] == ["a", "b"]


# --------------------------------------------------------------------------- bad input

BAD = [
    # unknown keys, in every table
    ("colour", 1, "colour", "unknown"),
    ("workspace.mn", [0, 0, 0], "workspace.mn", "unknown"),
    ("ships[0].pos", [1, 2, 3], "ships[0].pos", "unknown"),
    ("ships[1].manifest[1].rdc", 5.0, "ships[1].manifest[1].rdc", "unknown"),
    ("obstacles[0].centre", [1, 2, 3], "obstacles[0].centre", "unknown"),
    ("obstacles[1].radius", 3.0, "obstacles[1].radius", "unknown"),
    ("obstacles[2].axes", [0, 0, 1], "obstacles[2].axes", "unknown"),
    ("sensing.Q", 100, "sensing.Q", "unknown"),
    ("noise.sigma", 1.0, "noise.sigma", "unknown"),
    ("policy.frontiers", "first", "policy.frontiers", "unknown"),
    ("delays.hop_s", 1.0, "delays.hop_s", "unknown"),
    ("faults.count", 1, "faults.count", "unknown"),
    # wrong types
    ("dt", "1.0", "dt", "number"),
    ("dt", True, "dt", "number"),
    ("seed", 1.5, "seed", "integer"),
    ("seed", "1", "seed", "integer"),
    ("ships[0].robots", 2.5, "ships[0].robots", "integer"),
    ("ships[0].robots", False, "ships[0].robots", "integer"),
    ("ships[0].position", {"x": 1.0}, "ships[0].position", "list"),
    ("ships[0].position", [1.0, 2.0], "ships[0].position", "list of 3"),
    ("ships[0].position[1]", "50", "ships[0].position[1]", "number"),
    ("ships[0].position[2]", True, "ships[0].position[2]", "number"),
    ("workspace.max", {"x": 1}, "workspace.max", "list"),
    ("workspace", [1, 2, 3], "workspace", "table"),
    ("ships", {"name": "a"}, "ships", "array of tables"),
    ("ships[0]", [1, 2], "ships[0]", "table"),
    ("ships[0].name", 3, "ships[0].name", "string"),
    ("ships[1].manifest", {"r_dc": 3.0}, "ships[1].manifest", "list"),
    ("ships[1].manifest[0]", 5, "ships[1].manifest[0]", "table"),
    ("ships[1].manifest[0].speed", "fast", "ships[1].manifest[0].speed", "number"),
    ("obstacles", {"type": "sphere"}, "obstacles", "array of tables"),
    ("obstacles[0].radius", [1.0], "obstacles[0].radius", "number"),
    ("obstacles[0].type", 1, "obstacles[0].type", "string"),
    ("sensing", 3, "sensing", "table"),
    ("faults.replace", 1, "faults.replace", "true or false"),
    ("faults.ids", {"a": 1}, "faults.ids", "list"),
    ("name", 5, "name", "string"),
    # zero and negative where a positive number is needed
    ("dt", 0.0, "dt", "> 0"),
    ("dt", -1.0, "dt", "> 0"),
    ("time_limit_s", 0, "time_limit_s", "> 0"),
    ("ships[1].manifest[0].r_dc", 0.0, "ships[1].manifest[0].r_dc", "> 0"),
    ("ships[1].manifest[0].r_dc", -5.0, "ships[1].manifest[0].r_dc", "> 0"),
    ("ships[1].manifest[1].r_d", 0.0, "ships[1].manifest[1].r_d", "> 0"),
    ("ships[1].manifest[1].r_c", -70.0, "ships[1].manifest[1].r_c", "> 0"),
    ("ships[1].manifest[0].speed", 0.0, "ships[1].manifest[0].speed", "> 0"),
    ("ships[1].manifest[1].speed", -1.0, "ships[1].manifest[1].speed", "> 0"),
    ("obstacles[0].radius", 0.0, "obstacles[0].radius", "> 0"),
    ("obstacles[2].radius", -2.0, "obstacles[2].radius", "> 0"),
    ("obstacles[2].height", 0.0, "obstacles[2].height", "> 0"),
    ("obstacles[2].axis", [0.0, 0.0, 0.0], "obstacles[2].axis", "zero vector"),
    ("ships[0].robots", 0, "ships[0].robots", ">= 1"),
    ("seed", -1, "seed", ">= 0"),
    ("noise.placement_sigma", -0.5, "noise.placement_sigma", ">= 0"),
    ("delays.per_hop_s", -0.5, "delays.per_hop_s", ">= 0"),
    ("sensing.steps", 1, "sensing.steps", ">= 2"),
    ("faults.break", -1, "faults.break", ">= 0"),
    # NaN and infinities (TOML nan, inf)
    ("dt", math.nan, "dt", "finite"),
    ("dt", math.inf, "dt", "finite"),
    ("time_limit_s", -math.inf, "time_limit_s", "finite"),
    ("ships[0].position[0]", math.nan, "ships[0].position[0]", "finite"),
    ("workspace.max[2]", math.inf, "workspace.max[2]", "finite"),
    ("obstacles[0].radius", math.inf, "obstacles[0].radius", "finite"),
    ("obstacles[0].center[1]", -math.inf, "obstacles[0].center[1]", "finite"),
    ("ships[1].manifest[1].r_c", math.nan, "ships[1].manifest[1].r_c", "finite"),
    ("noise.range_sigma", math.nan, "noise.range_sigma", "finite"),
    ("seed", math.nan, "seed", "integer"),
    # integers beyond a float or TOML's 64 bits
    ("dt", 10**400, "dt", "too large"),
    ("ships[0].position[0]", -(10**400), "ships[0].position[0]", "too large"),
    ("seed", 2**64, "seed", "<= 9223372036854775807"),
    # ships outside the workspace, each axis
    ("ships[0].position", [-1.0, 50.0, 0.0], "ships[0].position", "outside the workspace (x"),
    ("ships[0].position", [50.0, 200.5, 0.0], "ships[0].position", "outside the workspace (y"),
    ("ships[0].position", [50.0, 50.0, -0.1], "ships[0].position", "outside the workspace (z"),
    # (ships inside an obstacle: tests/test_validate.py)
    # empty workspace
    ("workspace.max", [200.0, 0.0, 200.0], "workspace.max", "y must exceed"),
    ("workspace.max", [-1.0, 200.0, 200.0], "workspace.max", "x must exceed"),
    ("workspace.max", [200.0, 200.0, 0.0], "workspace.max", "z must exceed"),
    # choices
    ("policy.frontier", "closest", "policy.frontier", "must be one of"),
    ("sensing.scheme", "spiral", "sensing.scheme", "must be one of"),
    ("obstacles[0].type", "cone", "obstacles[0].type", "must be one of"),
    ("ships[0].manifest", "papers", "ships[0].manifest", '"paper"'),
    ("ships[1].manifest", [], "ships[1].manifest", "non-empty"),
    ("ships", [], "ships", "non-empty"),
    # contradictions and keys that would be ignored
    ("ships[1].manifest[0].r_d", 90.0, "ships[1].manifest[0].r_d", "conflicts with r_dc"),
    ("ships[1].manifest[0].r_c", 90.0, "ships[1].manifest[0].r_c", "conflicts with r_dc"),
    ("ships[1].manifest[1].r_c", DELETE, "ships[1].manifest[1].r_c", "missing"),
    ("ships[1].manifest[0].r_dc", DELETE, "ships[1].manifest[0].r_dc", "missing"),
    ("ships[0].robots", DELETE, "ships[0].robots", "missing"),
    ("ships[0].position", DELETE, "ships[0].position", "missing"),
    ("ships[1].name", "a", "ships[1].name", "unique"),
    ("workspace", DELETE, "workspace", "missing"),
    ("ships", DELETE, "ships", "missing"),
    ("obstacles[0].type", DELETE, "obstacles[0].type", "missing"),
    ("sensing.q", 500, "sensing.q", "does not apply"),
    ("policy.margin", 50.0, "policy.margin", "smaller than the smallest r_dc"),
    ("noise.placement_sigma", 17.0, "policy.margin", "the default, 3 * noise.placement_sigma"),
    ("faults.break", 6, "faults.break", "carry 5"),
    ("faults", {"ids": [0, 5]}, "faults.ids[1]", "no robot 5"),
    ("name", "", "name", "empty"),
    ("name", "runs/x", "name", "directory"),
    ("ships[0].name", "", "ships[0].name", "empty"),
]
BAD += [
    ("obstacles[1].max", [40.0, 140.0, 200.0], "obstacles[1].max", "exceed min"),
    ("faults", {"break": 1, "ids": [2]}, "faults.ids", "not both"),
    ("faults", {"ids": [2, 2]}, "faults.ids[1]", "twice"),
    ("faults.ids", [0, -1], "faults.ids[1]", "robot id"),
    ("sensing", {"scheme": "fibonacci", "steps": 10}, "sensing.steps", "does not apply"),
    ("sensing", {"scheme": "fibonacci", "q": 3}, "sensing.q", ">= 4"),
    ("sensing.steps", 1001, "sensing.steps", "<= 1000"),
    ("ships[0].robots", 100_001, "ships[0].robots", "<= 100000"),
    ("noise.elevation_sigma_deg", -0.1, "noise.elevation_sigma_deg", ">= 0"),
    ("noise.elevation_sigma_deg", "0.1", "noise.elevation_sigma_deg", "must be a number"),
]


def test_elevation_reading_is_absent_unless_asked_for(tmp_path):
    assert load_scene(write(tmp_path, base_doc())).noise.elevation_sigma_deg is None
    doc = mutate(base_doc(), "noise.elevation_sigma_deg", 0.25)
    assert load_scene(write(tmp_path, doc)).noise.elevation_sigma_deg == 0.25


@pytest.mark.parametrize("dotted,value,key,word", BAD, ids=[f"{b[0]}={b[1]!r}"[:60] for b in BAD])
def test_bad_value(tmp_path, dotted, value, key, word):
    expect_error(write(tmp_path, mutate(base_doc(), dotted, value)), key, word)


@pytest.mark.parametrize("text,where", [
    ("name = \n", "line 1"),
    ("[workspace]\nmin = [0, 0, 0\n", "end of document"),
    ("a = 1\na = 2\n", "line 2"),
    ("[[ships]]\nposition = [1, 2, 3]\n[ships]\n", "line 3"),
])
def test_toml_syntax_error(tmp_path, text, where):
    err = expect_error(write(tmp_path, text), "", "TOML syntax error")
    assert where in err.problem  # tomllib says where


def test_not_utf8_and_missing_file(tmp_path):
    path = tmp_path / "latin1.toml"
    path.write_bytes("name = \"caf\xe9\"\n".encode("latin-1"))
    expect_error(path, "", "UTF-8")
    expect_error(tmp_path / "nowhere.toml", "", "cannot read")


def test_byte_order_mark_is_accepted(tmp_path):
    path = tmp_path / "bom.toml"
    path.write_bytes(b"\xef\xbb\xbf" + to_toml(base_doc()).encode())
    assert load_scene(path).name == "t"


# --------------------------------------------------------------------------- files named by a scene
# (what is in them is checked with the geometry: tests/test_validate.py)


def test_missing_mesh_file(tmp_path):
    path = write(tmp_path, with_obstacle({"type": "mesh", "file": "rock.stl"}))
    expect_error(path, "obstacles[0].file", "file not found: rock.stl")


# --------------------------------------------------------------------------- properties

NAMES = st.text(alphabet="abcdefghijklmnopqrstuvwxyz0123456789_-", min_size=1, max_size=8)
LENGTH = st.floats(0.5, 150.0, allow_nan=False)


@st.composite
def scenes(draw):
    """A random valid scene as (document, expected Scene fields)."""
    lo = [draw(st.floats(-100.0, 100.0)) for _ in range(3)]
    size = [draw(st.floats(1.0, 400.0)) for _ in range(3)]
    hi = [a + s for a, s in zip(lo, size)]
    doc: dict = {"workspace": {"min": lo, "max": hi}}
    expected: dict = {"workspace": Workspace(tuple(lo), tuple(hi))}

    ships, ship_docs = [], []
    names = draw(st.lists(NAMES, min_size=1, max_size=3, unique=True))
    for k, name in enumerate(names):
        pos = [a + draw(st.floats(0.0, 1.0)) * (b - a) for a, b in zip(lo, hi)]
        pos = [min(max(p, a), b) for p, a, b in zip(pos, lo, hi)]  # rounding may leave the box
        ship = {"name": name, "position": pos}
        if draw(st.booleans()):
            count = draw(st.integers(1, 12))
            ship.update(robots=count, manifest="paper")
            robots = tuple(paper_robot(i) for i in range(1, count + 1))
        else:
            specs, table = [], []
            for _ in range(draw(st.integers(1, 4))):
                speed = draw(st.floats(0.1, 10.0))
                if draw(st.booleans()):
                    r_dc = draw(LENGTH)
                    table.append({"r_dc": r_dc, "speed": speed})
                else:
                    r_d, r_c = draw(LENGTH), draw(LENGTH)
                    table.append({"r_d": r_d, "r_c": r_c, "speed": speed})
                    r_dc = min(r_d, r_c)
                specs.append(RobotSpec(r_dc, speed))
            ship["manifest"] = table
            count = draw(st.one_of(st.none(), st.integers(1, 9)))
            if count is not None:
                ship["robots"] = count
            count = count or len(specs)
            robots = tuple(specs[i % len(specs)] for i in range(count))
        ship_docs.append(ship)
        ships.append(Ship(name, tuple(pos), robots))
    doc["ships"] = ship_docs
    expected["ships"] = tuple(ships)
    n_robots = sum(len(s.robots) for s in ships)

    obstacles, obs_docs = [], []
    ship_xyz = np.array([s.position for s in ships])
    for _ in range(draw(st.integers(0, 2))):
        kind = draw(st.sampled_from(["sphere", "box", "cylinder"]))
        c = [draw(st.floats(-150.0, 250.0)) for _ in range(3)]
        if kind == "sphere":
            r = draw(st.floats(0.5, 40.0))
            if np.min(np.linalg.norm(ship_xyz - c, axis=1)) <= r + 1e-3:
                continue
            obs_docs.append({"type": "sphere", "center": c, "radius": r})
            obstacles.append(Sphere(tuple(c), r))
        elif kind == "box":
            e = [draw(st.floats(0.5, 60.0)) for _ in range(3)]
            b_lo, b_hi = [a - h for a, h in zip(c, e)], [a + h for a, h in zip(c, e)]
            margin = np.all((ship_xyz > np.array(b_lo) - 1e-3) & (ship_xyz < np.array(b_hi) + 1e-3), axis=1)
            if margin.any():
                continue
            obs_docs.append({"type": "box", "min": b_lo, "max": b_hi})
            obstacles.append(Box(tuple(b_lo), tuple(b_hi)))
        else:
            r, h = draw(st.floats(0.5, 30.0)), draw(st.floats(0.5, 60.0))
            if np.min(np.linalg.norm(ship_xyz - c, axis=1)) <= math.hypot(r, h / 2) + 1e-3:
                continue
            axis = [draw(st.floats(-1.0, 1.0)) for _ in range(3)]
            norm = math.sqrt(sum(a * a for a in axis))
            if norm < 0.1:
                continue
            obs_docs.append({"type": "cylinder", "center": c, "radius": r, "height": h, "axis": axis})
            obstacles.append(Cylinder(tuple(c), r, h, tuple(a / norm for a in axis)))
    if obs_docs:
        doc["obstacles"] = obs_docs
    expected["obstacles"] = tuple(obstacles)

    for key, strat, default in [("seed", st.integers(0, 2**63 - 1), 0),
                                ("dt", st.floats(1e-2, 10.0), 1.0),
                                ("time_limit_s", st.floats(1.0, 1e7), 1.0e6)]:
        value = draw(st.one_of(st.none(), strat))
        if value is not None:
            doc[key] = value
        expected[key] = default if value is None else value
    name = draw(st.one_of(st.none(), NAMES))
    if name is not None:
        doc["name"] = name
    expected["name"] = name or "scene"

    scheme = draw(st.sampled_from(["rotation", "fibonacci"]))
    steps = draw(st.integers(2, 60)) if scheme == "rotation" else 36
    q = draw(st.integers(4, 5000)) if scheme == "fibonacci" else 1296
    doc["sensing"] = {"scheme": scheme, **({"steps": steps} if scheme == "rotation" else {"q": q})}
    expected["sensing"] = Sensing(scheme, steps, q)

    sig = [draw(st.floats(0.0, 2.0)) for _ in range(4)]
    doc["noise"] = dict(zip(["placement_sigma", "bearing_sigma_deg", "range_sigma", "depth_sigma"], sig))
    expected["noise"] = Noise(*sig)
    smallest = min(spec.r_dc for s in ships for spec in s.robots)
    frontier = draw(st.sampled_from(POLICIES))
    doc["policy"] = {"frontier": frontier}
    if 3 * sig[0] < smallest and draw(st.booleans()):
        margin = 3 * sig[0]
    else:
        margin = draw(st.floats(0.0, smallest, exclude_max=True))
        doc["policy"]["margin"] = margin
    expected["policy"] = Policy(frontier, margin)
    delays = [draw(st.floats(0.0, 100.0)) for _ in range(3)]
    doc["delays"] = dict(zip(["path_search_s", "per_hop_s", "ack_timeout_s"], delays))
    expected["delays"] = Delays(*delays)
    replace = draw(st.booleans())
    if draw(st.booleans()):
        count = draw(st.integers(0, n_robots))
        doc["faults"] = {"break": count, "replace": replace}
        expected["faults"] = Faults(count, (), replace)
    else:
        ids = draw(st.lists(st.integers(0, n_robots - 1), unique=True, max_size=5))
        doc["faults"] = {"ids": ids, "replace": replace}
        expected["faults"] = Faults(0, tuple(ids), replace)
    return doc, expected


@pytest.fixture(scope="module")
def scratch():
    with tempfile.TemporaryDirectory() as d:
        yield Path(d)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(scenes())
def test_random_scene_round_trips(scratch, case):
    doc, expected = case
    path = write(scratch, doc)
    scene = load_scene(path)
    assert scene == Scene(path=path, sha256=hashlib.sha256(path.read_bytes()).hexdigest(), **expected)


def _leaves(node, prefix=""):
    """Every (dotted key, value) of a document, tables and lists included."""
    if isinstance(node, dict):
        for k, v in node.items():
            key = f"{prefix}.{k}" if prefix else k
            yield key, v
            yield from _leaves(v, key)
    elif isinstance(node, list):
        for k, v in enumerate(node):
            key = f"{prefix}[{k}]"
            yield key, v
            yield from _leaves(v, key)


# Keys whose value must be > 0 or >= 0: a negative value is always wrong there.
NONNEGATIVE = {"r_dc", "r_d", "r_c", "speed", "dt", "time_limit_s", "radius", "height", "robots",
               "steps", "q", "seed", "placement_sigma", "bearing_sigma_deg", "range_sigma",
               "depth_sigma", "margin", "path_search_s", "per_hop_s", "ack_timeout_s", "break"}


@st.composite
def corruptions(draw):
    """A valid document with exactly one key made wrong, and the key the error must name."""
    doc, _ = draw(scenes())
    leaves = list(_leaves(doc))
    tables = [("", doc)] + [(k, v) for k, v in leaves if isinstance(v, dict)]
    how = draw(st.sampled_from(["unknown key", "wrong type", "negative", "nan", "inf"]))
    if how == "unknown key":
        where, _ = draw(st.sampled_from(tables))
        new = draw(st.sampled_from(["colour", "radius_m", "Name", "shipz", "r-dc", "x"]))
        if where == "":
            target = new
        else:
            target = f"{where}.{new}"
            owner = dict(_leaves(doc))[where]
            if new in owner:
                new = new + "_"
                target = f"{where}.{new}"
        doc = mutate(doc, target, draw(st.sampled_from([1, "a", [1.0], {"k": 1}])))
        return doc, target
    numbers = [(k, v) for k, v in leaves
               if isinstance(v, (int, float)) and not isinstance(v, bool)]
    if how in ("nan", "inf"):
        key, _ = draw(st.sampled_from(numbers))
        value = math.nan if how == "nan" else draw(st.sampled_from([math.inf, -math.inf]))
        return mutate(doc, key, value), key
    if how == "negative":
        candidates = [(k, v) for k, v in numbers if k.rsplit(".", 1)[-1] in NONNEGATIVE]
        key, v = draw(st.sampled_from(candidates))
        return mutate(doc, key, type(v)(-abs(v) - 1)), key
    key, v = draw(st.sampled_from(leaves))
    if isinstance(v, bool):
        wrong = [1, "yes"]
    elif isinstance(v, (int, float)):
        wrong = ["1", True, {"v": 1}, [1]]
    elif isinstance(v, str):
        wrong = [1, [v], {"v": v}]
    elif isinstance(v, list):
        wrong = [{"v": 1}, "list", 3.0]
    else:
        wrong = [[1, 2], "table", 3]
    if key.endswith("faults.ids"):
        wrong = [w for w in wrong if not isinstance(w, list)]
    return mutate(doc, key, draw(st.sampled_from(wrong))), key


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(corruptions())
def test_single_key_corruption_raises_input_error(scratch, case):
    doc, key = case
    path = write(scratch, doc)
    try:
        load_scene(path)
    except InputError as err:
        # A wrong type deep in a structure may be reported at the element that shows it
        # (manifest = ["paper"] -> manifest[0] is not a table).
        assert err.key == key or err.key.startswith((key + ".", key + "[")), str(err)
        assert str(err).startswith(f"{path}: {err.key}: ")
    else:
        pytest.fail(f"no error for a corrupted {key}")


# --------------------------------------------------------------------------- the documentation


def test_readme_names_every_key():
    """Every key the loader accepts appears in the format's key tables."""
    import uwcover.scene.load as load

    root = Path(__file__).resolve().parents[1]
    # scenes/README.md, and the physics keys (beyond the paper) in docs/scene-format.md
    text = (root / "scenes" / "README.md").read_text() + (root / "docs" / "scene-format.md").read_text()
    keys = set(load.TOP_KEYS).union(*load.TABLE_KEYS.values(), *load.OBSTACLE_KEYS.values())
    missing = sorted(k for k in keys if f"`{k}`" not in text)
    assert missing == []
    for word in load.POLICIES + load.SCHEMES:
        assert f'`"{word}"`' in text
    for kind in load.OBSTACLE_KEYS:
        assert f"| `{kind}` |" in text
