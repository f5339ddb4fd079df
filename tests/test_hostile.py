"""Hostile input, fuzzed: random mutations of valid scenes and deployments never give a
traceback, a hang or exit 0 for an invalid file; the deployment reader and its JSON Schema
reject the same documents; the limits refuse absurd values in one line before any
allocation. (``python bench/hostile.py`` runs 200+ such cases through subprocesses.)"""
from __future__ import annotations

import copy
import json
import math
from pathlib import Path

import jsonschema
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from uwcover import deployment as dio
from uwcover.errors import InputError
from uwcover.scene import parse_scene

ROOT = Path(__file__).resolve().parents[1]
SCHEMA = json.loads((ROOT / "uwcover" / "schemas" / "deployment-1.schema.json").read_text())
VALIDATOR = jsonschema.Draft202012Validator(SCHEMA)
TINY = {"name": "tiny", "seed": 1,
        "workspace": {"min": [0.0, 0.0, 0.0], "max": [60.0, 60.0, 60.0]},
        "ships": [{"name": "p1", "position": [30.0, 30.0, 0.0], "robots": 6, "manifest": "paper"}],
        "sensing": {"steps": 12},
        "noise": {"placement_sigma": 1.0}, "policy": {"margin": 3.0}, "delays": {"per_hop_s": 0.0},
        "faults": {"break": 0}}
HOSTILE = st.one_of(
    st.sampled_from([0, -1, 1, 2**63, -2**63 - 1, 10**400, 0.0, -0.0, 1e300, -1e300, 1e-320, 1e7 + 1,
                     math.nan, math.inf, -math.inf, True, False, None, "", "x" * 300, "many",
                     [], [1], [[0]], {}, {"a": 1}]),
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(-2**70, 2**70),
    st.text(max_size=5))


def leaves(doc, prefix=()):
    """Every path (tuple of keys and indices) into ``doc``, containers included."""
    out = [prefix] if prefix else []
    if isinstance(doc, dict):
        for k, v in doc.items():
            out += leaves(v, prefix + (k,))
    elif isinstance(doc, list):
        for k, v in enumerate(doc):
            out += leaves(v, prefix + (k,))
    return out


def mutated(doc, path, value, action):
    d = copy.deepcopy(doc)
    node = d
    for p in path[:-1]:
        node = node[p]
    last = path[-1]
    if action == "delete":
        del node[last]
    elif action == "extra" and isinstance(node, dict):
        node["unknown_" + str(last)] = value
    else:
        node[last] = value
    return d


def mutations(doc):
    paths = leaves(doc)
    return st.tuples(st.sampled_from(paths), HOSTILE, st.sampled_from(["set", "set", "set", "delete", "extra"]))


def no_nan(x) -> bool:
    """JSON proper has no NaN or Infinity (Python's reader accepts them; the reader refuses)."""
    if isinstance(x, float):
        return math.isfinite(x)
    if isinstance(x, dict):
        return all(no_nan(v) for v in x.values())
    if isinstance(x, list):
        return all(no_nan(v) for v in x)
    return True


# -- scenes ------------------------------------------------------------------------------------

@settings(max_examples=300, deadline=2000, suppress_health_check=[HealthCheck.too_slow])
@given(mutations(TINY))
def test_a_mutated_scene_is_read_or_refused_in_one_line(m):
    path, value, action = m
    doc = mutated(TINY, path, value, action)
    try:
        scene = parse_scene(doc)
    except InputError as err:
        assert "\n" not in str(err) and len(str(err)) < 600
        return
    # Accepted: every number it holds is finite and within the format's limits.
    assert all(math.isfinite(v) and abs(v) <= 1e7 for v in (*scene.workspace.min, *scene.workspace.max))
    assert scene.robot_count <= 100_000 and len(scene.name) <= 255


@pytest.mark.parametrize("change, key, word", [
    ({"workspace": {"min": [0.0, 0.0, 0.0], "max": [1e12, 1e12, 1e12]}}, "workspace.max[0]", "limit"),
    ({"obstacles": [{"type": "sphere", "center": [30.0, 30.0, 30.0], "radius": 1e299}]}, "obstacles[0].radius", "limit"),
    ({"dt": 1e-9}, "dt", "raise dt"),
    ({"ships": [{"position": [30.0, 30.0, 0.0], "robots": 6, "manifest": [{"r_dc": 1e300, "speed": 1.0}]}],
      "policy": {}}, "ships[0].manifest[0].r_dc", "limit"),
    ({"ships": [{"position": [30.0, 30.0, 0.0], "robots": 6, "manifest": [{"r_dc": 50.0, "speed": 1e-6}]}],
      "policy": {}}, "ships[0].manifest[0].speed", "raise the speed or dt"),
    ({"ships": [{"name": f"s{k}", "position": [30.0, 30.0, 0.0], "robots": 100_000} for k in range(300)]},
     "ships[1].robots", "limit is 100,000 in total"),
    ({"name": "n" * 100_000}, "name", "limit is 255"),
])
def test_limits_say_the_key_and_how_to_get_within_them(change, key, word):
    doc = {**copy.deepcopy(TINY), **change}
    with pytest.raises(InputError) as err:
        parse_scene(doc)
    assert err.value.key == key and word in err.value.problem, str(err.value)
    assert len(str(err.value)) < 400


# -- deployments -------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def good(tmp_path_factory):
    from uwcover.sim.engine import run

    folder = tmp_path_factory.mktemp("dep")
    scene_file = folder / "tiny.toml"
    from scene_files import to_toml

    scene_file.write_text(to_toml(TINY))
    from uwcover.scene import load_scene

    scene = load_scene(scene_file)
    dep = run(scene)
    dio.write(dep, folder / "deployment.json")
    return folder, json.loads((folder / "deployment.json").read_text())


#: What the reader checks beyond the schema (a schema cannot say it): the reader's problem.
SEMANTIC = ("duplicate robot id", "no robot has id")


def agree(doc) -> None:
    schema_ok = VALIDATOR.is_valid(doc)
    try:
        dio.from_json(doc)
        reader_ok, problem = True, ""
    except InputError as err:
        reader_ok, problem = False, err.problem
    if schema_ok and not reader_ok:
        assert any(w in problem for w in SEMANTIC), f"only the reader refuses: {problem}"
    assert not (reader_ok and not schema_ok), \
        f"only the schema refuses: {next(iter(VALIDATOR.iter_errors(doc))).message[:200]}"


@settings(max_examples=400, deadline=2000, suppress_health_check=[HealthCheck.too_slow,
                                                                   HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_the_reader_and_the_schema_refuse_the_same_mutations(good, data):
    _, doc = good
    path, value, action = data.draw(mutations(doc))
    d = mutated(doc, path, value, action)
    if not no_nan(d):
        with pytest.raises(InputError):
            dio.from_json(d)
        return
    agree(d)


@pytest.mark.parametrize("key, value", [
    ("edges", [[[0], 1, 10.0]]), ("ships.0.robots", "many"), ("ships.0.robots", -5),
    ("ships.0.dropped", [1]), ("pings.total", -7), ("robots.0.id", 2**63), ("robots.0.index", 0),
    ("robots.0.r_dc", 1e300), ("ships.0.name", "n" * 1000), ("scene_sha256", "zz"),
    ("files_sha256", {"rock.stl": "0" * 63}), ("robots.1.position", None),
])
def test_known_hostile_deployments_are_refused_by_both(good, key, value):
    _, doc = good
    d = copy.deepcopy(doc)
    node = d
    parts = [int(p) if p.isdigit() else p for p in key.split(".")]
    for p in parts[:-1]:
        node = node[p]
    node[parts[-1]] = value
    assert not VALIDATOR.is_valid(d)
    with pytest.raises(InputError):
        dio.from_json(d)


def test_deep_nesting_and_huge_files_are_refused_in_one_line(tmp_path):
    p = tmp_path / "deep.json"
    p.write_text("[" * 100_000 + "]" * 100_000)
    with pytest.raises(InputError, match="nested too deeply"):
        dio.read(p)
    s = tmp_path / "deep.toml"
    s.write_text("x = " + "[" * 100_000 + "]" * 100_000 + "\n")
    from uwcover.scene import load_scene

    with pytest.raises(InputError, match="nested too deeply"):
        load_scene(s)


@settings(max_examples=25, deadline=10_000, suppress_health_check=[HealthCheck.too_slow,
                                                                  HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_the_verifier_never_passes_an_invalid_file_nor_crashes(good, tmp_path_factory, data, capsys):
    from uwcover_verify.cli import main

    folder, doc = good
    path, value, action = data.draw(mutations(doc))
    d = mutated(doc, path, value, action)
    f = folder / "mutated.json"
    f.write_text(json.dumps(d))
    rc = main([str(f), "--resolution", "4", "--no-los", "--quiet"])
    out = capsys.readouterr()
    assert "Traceback" not in out.err
    assert rc in (0, 1, 2), out.err
    if rc == 0:
        assert no_nan(d) and VALIDATOR.is_valid(d), "exit 0 for a file its schema refuses"
    if rc == 2:
        assert len(out.err.strip().splitlines()) == 1


@pytest.mark.parametrize("name", ["a\x85b", "a\nb", "a\u2028b", "a\x1bb"])
def test_a_scene_name_with_line_breaks_or_control_characters_is_refused_in_one_line(good, name, capsys):
    # Found by the test above: a scene path holding U+0085 (a line break to str.splitlines)
    # printed as two lines. Each such character is written as its escape.
    from uwcover_verify.cli import main

    folder, doc = good
    f = folder / "renamed.json"
    f.write_text(json.dumps({**doc, "scene": name}))
    assert main([str(f), "--resolution", "4", "--no-los", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and err.endswith("\n")
    assert name.encode("unicode_escape").decode("ascii") in err


def test_verify_internal_errors_are_3_with_the_traceback_saved(good, monkeypatch, capsys):
    import uwcover_verify.cli as verify_cli

    folder, _ = good

    def bug(args):
        raise ZeroDivisionError("planted")

    monkeypatch.setattr(verify_cli, "load_inputs", bug)
    assert verify_cli.main([str(folder / "deployment.json")]) == 3
    err = capsys.readouterr().err.strip()
    assert err.startswith("verify: internal error: ZeroDivisionError: planted (traceback in ")
    saved = Path(err.rsplit("traceback in ", 1)[1].rstrip(")"))
    assert "planted" in saved.read_text()
    saved.unlink()


@pytest.mark.parametrize("flags", [["--resolution", "1000"], ["--resolution", "1e-320"],
                                   ["--resolution", "0.0001"], ["--json", "{dep}"], ["--rrd", "{dep}"],
                                   ["--json", "/dev/full"]])
def test_verify_refuses_coarse_grids_huge_grids_and_outputs_that_destroy_inputs(good, flags, capsys):
    from uwcover_verify.cli import main

    folder, _ = good
    dep = folder / "deployment.json"
    before = dep.read_bytes()
    rc = main([str(dep), "--quiet", *[f.format(dep=dep) for f in flags]])
    err = capsys.readouterr().err
    assert rc == 2 and "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    assert dep.read_bytes() == before
    assert Path("/dev/full").is_char_device()


def test_coarse_is_accepted_when_asked_and_said_so(good, capsys):
    from uwcover_verify.cli import main

    folder, _ = good
    rc = main([str(folder / "deployment.json"), "--resolution", "1000", "--coarse",
               "--json", str(folder / "v.json")])
    out = capsys.readouterr().out
    assert rc in (0, 1) and "inconclusive" in out
    assert json.loads((folder / "v.json").read_text())["inputs"]["coarse"] is True
