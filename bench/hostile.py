"""Hostile inputs, crashes, full disks and signals: every case must end in exit 2 (bad input,
or an output that cannot be written), in a correct verdict, or in the shell's status for a
signal (130 Ctrl-C, 141 a closed stdout, 143 SIGTERM), with no traceback and within 60 s.

    python bench/hostile.py [--jobs N] [--only WORD] [--list]
    python bench/hostile.py --kill 20        # SIGKILL / SIGINT at random points of 20 runs

Each case runs ``uwcover`` (or ``python -m verify``) in a subprocess on a tiny scene and a
deployment made from it, and is judged by its exit status, its stderr (no ``Traceback``) and
its wall time. Cases that need root (a full or read-only file system) are skipped without it.
Prints a table of counts per class and every case that went wrong; exit status 1 if any did.
"""
from __future__ import annotations

import argparse
import copy
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from tests.scene_files import tiny_doc, to_toml  # noqa: E402  (the tests' scene builder)

PY = sys.executable
TIMEOUT = 60.0

TINY = to_toml(tiny_doc())


@dataclass
class Case:
    cls: str
    name: str
    argv: list[str]
    expect: tuple[int, ...]          # allowed exit codes
    check: object = None             # extra check(case, proc) -> problem or None
    module: str = "uwcover.cli"      # "uwcover.cli" or "verify"
    stdin: bytes | None = None
    result: dict = field(default_factory=dict)


def uw(*args) -> list[str]:
    return [PY, "-c", "import sys; from uwcover.cli import main; sys.exit(main())", *map(str, args)]


def vf(*args) -> list[str]:
    return [PY, "-m", "verify", *map(str, args)]


def toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return {float("inf"): "inf", float("-inf"): "-inf"}.get(v, "nan" if v != v else repr(v))
    if isinstance(v, (int,)):
        return str(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k} = {toml_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(v)


def scene_text(doc: dict) -> str:
    lines, tables = [], []
    for k, v in doc.items():
        if isinstance(v, dict):
            tables.append(f"[{k}]")
            tables += [f"{kk} = {toml_value(vv)}" for kk, vv in v.items()]
        elif isinstance(v, list) and v and all(isinstance(x, dict) for x in v):
            for item in v:
                tables.append(f"[[{k}]]")
                tables += [f"{kk} = {toml_value(vv)}" for kk, vv in item.items()]
        else:
            lines.append(f"{k} = {toml_value(v)}")
    return "\n".join(lines + tables) + "\n"


def tiny_doc() -> dict:
    return {"name": "tiny", "seed": 1,
            "workspace": {"min": [0.0, 0.0, 0.0], "max": [60.0, 60.0, 60.0]},
            "ships": [{"name": "p1", "position": [30.0, 30.0, 0.0], "robots": 6, "manifest": "paper"}],
            "sensing": {"steps": 12}}


def set_key(doc: dict, key: str, value):
    d = copy.deepcopy(doc)
    node = d
    parts = key.replace("]", "").replace("[", ".").split(".")
    for p in parts[:-1]:
        node = node[int(p)] if p.isdigit() else node.setdefault(p, {})
    last = parts[-1]
    if last.isdigit():
        node[int(last)] = value
    else:
        node[last] = value
    return d


def mutate_json(doc: dict, key: str, value) -> dict:
    return set_key(doc, key, value)


def full_disk(folder: Path) -> bool:
    """Mount a 64 kB tmpfs on ``folder`` and fill it to the last block (needs root): whether
    it could be mounted."""
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", folder]).returncode != 0:
        return False
    try:
        with open(folder / "filler", "wb") as f:
            while True:
                f.write(b"\0" * 4096)
                f.flush()
    except OSError:
        pass
    return True


def root_available() -> bool:
    return hasattr(os, "geteuid") and os.geteuid() == 0 and shutil.which("mount") is not None


def build(tmp: Path) -> list[Case]:
    """Every case, with its files made under ``tmp``."""
    (tmp / "tiny.toml").write_text(TINY)
    base = tmp / "base"
    proc = subprocess.run(uw("run", tmp / "tiny.toml", "--out", base, "--resolution", "4"),
                          capture_output=True, timeout=120)
    if proc.returncode != 0:
        raise SystemExit(f"the base run failed:\n{proc.stderr.decode()}")
    dep_doc = json.loads((base / "deployment.json").read_text())
    dep_doc["scene"] = str((tmp / "tiny.toml").resolve())
    cases: list[Case] = []

    def scene_case(cls: str, name: str, doc_or_text, *extra, expect=(2,), command="run"):
        p = tmp / "scenes" / f"{len(cases):03d}.toml"
        p.parent.mkdir(exist_ok=True)
        p.write_text(doc_or_text if isinstance(doc_or_text, str) else scene_text(doc_or_text))
        argv = uw(command, p, *extra) if command != "run" else \
            uw("run", p, "--out", tmp / "out" / f"{len(cases):03d}", "--resolution", "4", "--no-plot", *extra)
        cases.append(Case(cls, name, argv, expect))

    def dep_case(cls: str, name: str, doc_or_text, *extra, expect=(2,), check=None):
        p = tmp / "deps" / f"{len(cases):03d}.json"
        p.parent.mkdir(exist_ok=True)
        p.write_text(doc_or_text if isinstance(doc_or_text, str) else json.dumps(doc_or_text))
        cases.append(Case(cls, name, vf(p, "--resolution", "4", "--quiet", *extra), expect, check=check))

    # -- scenes: absurd, non-finite, wrong-typed values at every numeric key ------------------
    doc = tiny_doc()
    keys = ["seed", "dt", "time_limit_s", "workspace.max[0]", "workspace.min[2]", "ships[0].position[0]",
            "ships[0].robots", "sensing.steps", "noise.placement_sigma", "noise.bearing_sigma_deg",
            "policy.margin", "delays.per_hop_s", "faults.break"]
    values = [1e300, -1e300, 1e-320, "x", [1, 2], True, 2**70]
    for key in keys:
        for v in values:
            d = set_key(doc, key, v)
            # Some are valid: 1e-320 as a sigma is a (tiny) legal value; the run then passes or fails.
            # 1e-320 is a legal (tiny) value of these keys: the run then passes or fails.
            ok_ish = v == 1e-320 and (key.split(".")[0] in ("noise", "policy", "delays", "time_limit_s")
                                      or key.startswith("ships[0].position"))
            scene_case("scene values", f"{key} = {str(v)[:12]}", d, expect=(0, 1) if ok_ish else (2,))
    for key in ["dt", "workspace.max[1]", "noise.range_sigma"]:
        for v in (float("nan"), float("inf")):
            scene_case("scene values", f"{key} = {v}", set_key(doc, key, v))
    scene_case("scene limits", "workspace 1e12", set_key(doc, "workspace.max", [1e12, 1e12, 1e12]))
    scene_case("scene limits", "workspace 1e6 at 1 m voxels",
               set_key(doc, "workspace.max", [1e6, 1e6, 1e6]), "--resolution", "1")
    scene_case("scene limits", "sphere radius 1e299",
               set_key(doc, "obstacles", [{"type": "sphere", "center": [30.0, 30.0, 40.0], "radius": 1e299}]))
    scene_case("scene limits", "dt = 1e-9", set_key(doc, "dt", 1e-9))
    scene_case("scene limits", "r_dc = 1e300", set_key(doc, "ships[0].manifest", [{"r_dc": 1e300, "speed": 1.0}]))
    scene_case("scene limits", "speed = 1e-6", set_key(doc, "ships[0].manifest", [{"r_dc": 50.0, "speed": 1e-6}]))
    scene_case("scene limits", "300 ships x 100,000 robots",
               set_key(doc, "ships", [{"name": f"s{k}", "position": [30.0, 30.0, 0.0], "robots": 100_000}
                                      for k in range(300)]))
    scene_case("scene limits", "name of 100,000 characters", set_key(doc, "name", "n" * 100_000))
    scene_case("scene limits", "ship name of 10,000 characters", set_key(doc, "ships[0].name", "s" * 10_000))
    big = tmp / "big.stl"
    with open(big, "wb") as f:  # a binary STL header that claims a billion triangles
        f.write(b"\0" * 80 + (1_000_000_000).to_bytes(4, "little") + b"\0" * 100)
    scene_case("scene limits", "mesh of 1e9 faces", set_key(doc, "obstacles", [{"type": "mesh", "file": str(big)}]))
    loop = tmp / "loop.stl"
    if not loop.is_symlink():
        os.symlink(loop, loop)
    scene_case("scene limits", "mesh path a symlink loop",
               set_key(doc, "obstacles", [{"type": "mesh", "file": str(loop)}]))
    scene_case("scene limits", "mesh path a directory", set_key(doc, "obstacles", [{"type": "mesh", "file": str(tmp)}]))
    scene_case("scene limits", "mesh not a mesh", set_key(doc, "obstacles", [{"type": "mesh", "file": str(tmp / "tiny.toml")}]))
    scene_case("scene files", "TOML syntax error", "name = \n[[")
    scene_case("scene files", "binary garbage", "\x00\x01\x02")
    scene_case("scene files", "empty file", "")
    scene_case("scene files", "100k-deep inline array", "x = " + "[" * 100_000 + "]" * 100_000 + "\n")
    scene_case("scene files", "unknown key", set_key(doc, "colour", "red"))
    scene_case("scene files", "ship outside", set_key(doc, "ships[0].position", [30.0, 30.0, -5.0]))
    for cmd in ("estimate", "stats"):
        scene_case("scene files", f"{cmd}: dt = 1e-9", set_key(doc, "dt", 1e-9), "--seeds", "1", command=cmd)
        scene_case("scene files", f"{cmd}: --seeds 0", doc, "--seeds", "0", command=cmd)
    cases.append(Case("scene files", "scene missing", uw("run", tmp / "nope.toml", "--out", tmp / "o-missing"), (2,)))
    cases.append(Case("scene files", "scene a directory", uw("run", tmp, "--out", tmp / "o-dir"), (2,)))

    # -- run flags -------------------------------------------------------------------------
    tiny = tmp / "tiny.toml"
    for flag, value in [("--resolution", "0.001"), ("--resolution", "inf"), ("--resolution", "nan"),
                        ("--resolution", "1e-320"), ("--resolution", "0"), ("--resolution", "-1"),
                        ("--resolution", "1000"), ("--resolution", "x"), ("--seed", "-1"),
                        ("--seed", str(2**70)), ("--margin", "1e300"), ("--margin", "-1"),
                        ("--break", str(10**20)), ("--repair-rounds", "0"), ("--policy", "best")]:
        cases.append(Case("run flags", f"{flag} {value}",
                          uw("run", tiny, "--out", tmp / "out" / f"f{len(cases)}", "--no-plot", flag, value), (2,)))
    cases.append(Case("run flags", "--resolution 1000 --coarse",
                      uw("run", tiny, "--out", tmp / "out" / "coarse", "--no-plot", "--resolution", "1000",
                         "--coarse"), (0, 1)))

    # -- outputs -----------------------------------------------------------------------------
    (tmp / "afile").write_text("x")
    (tmp / "adir").mkdir(exist_ok=True)
    outs = [("--out a file", ["--out", tmp / "afile"], (2,)),
            ("--out under a file", ["--out", tmp / "afile" / "sub"], (2,)),
            ("--out the scene file", ["--out", tiny], (2,)),
            ("--rrd a directory", ["--out", tmp / "out" / "r1", "--rrd", tmp / "adir"], (2,)),
            ("--rrd the scene file", ["--out", tmp / "out" / "r2", "--rrd", tiny], (2,)),
            ("--rrd /dev/full", ["--out", tmp / "out" / "r3", "--rrd", "/dev/full"], (2,)),
            ("--rrd /dev/null", ["--out", tmp / "out" / "r4", "--rrd", "/dev/null"], (0, 1)),
            ("--rrd under a file", ["--out", tmp / "out" / "r5", "--rrd", tmp / "afile" / "x.rrd"], (2,))]
    for name, extra, expect in outs:
        cases.append(Case("outputs", f"run {name}", uw("run", tiny, "--resolution", "4", "--no-plot", *extra), expect))
    dep = base / "deployment.json"
    copy_dep = tmp / "dep-copy.json"
    copy_dep.write_text(json.dumps(dep_doc))
    for name, argv, expect in [
            ("verify D --json D", vf(copy_dep, "--resolution", "4", "--json", copy_dep), (2,)),
            ("verify D --json SCENE", vf(copy_dep, "--resolution", "4", "--json", tiny), (2,)),
            ("verify D --rrd D", vf(copy_dep, "--resolution", "4", "--rrd", copy_dep), (2,)),
            ("verify --json /dev/full", vf(copy_dep, "--resolution", "4", "--json", "/dev/full"), (2,)),
            ("verify --json /dev/null", vf(copy_dep, "--resolution", "4", "--json", "/dev/null"), (0,)),
            ("verify --json -", vf(copy_dep, "--resolution", "4", "--json", "-"), (0,)),
            ("verify --json /dev/stdout", vf(copy_dep, "--resolution", "4", "--json", "/dev/stdout"), (0,)),
            ("verify --json a directory", vf(copy_dep, "--resolution", "4", "--json", tmp / "adir"), (2,)),
            ("verify --json under a file", vf(copy_dep, "--resolution", "4", "--json", tmp / "afile" / "v.json"), (2,)),
            ("plot -o DIR", uw("plot", copy_dep, "-o", tmp / "adir"), (2,)),
            ("plot D -o D", uw("plot", copy_dep, "-o", copy_dep), (2,)),
            ("plot -o /dev/full", uw("plot", copy_dep, "-o", "/dev/full"), (2,)),
            ("plot -o under a file", uw("plot", copy_dep, "-o", tmp / "afile" / "f.png"), (2,)),
            ("estimate --json /dev/full", uw("estimate", tiny, "--seeds", "1", "--json", "/dev/full"), (2,)),
            ("estimate --json SCENE", uw("estimate", tiny, "--seeds", "1", "--json", tiny), (2,))]:
        cases.append(Case("outputs", name, argv, expect, check=_unchanged(copy_dep, tiny)))
    if root_available():
        full = tmp / "full"
        ro = tmp / "ro"
        for m in (full, ro):
            m.mkdir(exist_ok=True)
        if full_disk(full):
            cases.append(Case("outputs", "run --out on a full disk",
                              uw("run", tiny, "--resolution", "4", "--out", full / "o"), (2,)))
            cases.append(Case("outputs", "run --rrd on a full disk",
                              uw("run", tiny, "--resolution", "4", "--out", tmp / "out" / "fr", "--rrd",
                                 full / "r.rrd"), (2,)))
            cases.append(Case("outputs", "verify --json on a full disk (big verdict)",
                              vf(copy_dep, "--resolution", "4", "--json", full / "v.json", "--rrd", full / "v.rrd"),
                              (2,)))
        if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=1m,ro", "tmpfs", ro]).returncode == 0:
            cases.append(Case("outputs", "run --out read-only",
                              uw("run", tiny, "--resolution", "4", "--out", ro / "o"), (2,)))
            cases.append(Case("outputs", "verify --json read-only",
                              vf(copy_dep, "--resolution", "4", "--json", ro / "v.json"), (2,)))

    # -- deployments: wrong types, limits, lies ----------------------------------------------
    d0 = dep_doc
    for name, key, value in [
            ("edge id a list", "edges", [[[0], 1, 10.0]]),
            ("ships[].robots = 'many'", "ships[0].robots", "many"),
            ("ships[].robots = -5", "ships[0].robots", -5),
            ("ships[].dropped a list", "ships[0].dropped", [1]),
            ("ships[].name a number", "ships[0].name", 5),
            ("ships[].name of 1 MB", "ships[0].name", "n" * 1_000_000),
            ("ships[].position short", "ships[0].position", [1.0, 2.0]),
            ("ships[] unknown key", "ships[0].colour", "red"),
            ("pings.total = -7", "pings.total", -7),
            ("pings a list", "pings", [1]),
            ("robot id >= 2^63", "robots[0].id", 2**63),
            ("robot id negative", "robots[0].id", -1),
            ("robot id a float", "robots[0].id", 0.5),
            ("robot id a string", "robots[0].id", "0"),
            ("robot index 0", "robots[0].index", 0),
            ("r_dc = 1e300", "robots[0].r_dc", 1e300),
            ("r_dc = 0", "robots[0].r_dc", 0),
            ("r_dc = 10^400", "robots[0].r_dc", 10**400),
            ("position 1e300", "robots[1].position", [1e300, 0.0, 0.0]),
            ("position a string", "robots[1].position", "here"),
            ("status unknown", "robots[1].status", "lost"),
            ("status a list", "robots[1].status", ["placed"]),
            ("speed negative", "robots[1].speed", -1.0),
            ("t_drop negative", "robots[1].t_drop", -1.0),
            ("path not a list", "robots[1].path", 5),
            ("path waypoint short", "robots[1].path", [[1.0, 2.0]]),
            ("host a string", "robots[1].host", "zero"),
            ("edges weight negative", "edges", [[0, 1, -1.0]]),
            ("edge to unknown robot", "edges", [[0, 99, 1.0]]),
            ("edges not a list", "edges", {"a": 1}),
            ("scene_sha256 not hex", "scene_sha256", "zz"),
            ("scene_sha256 wrong", "scene_sha256", "0" * 64),
            ("scene a number", "scene", 5),
            ("scene missing file", "scene", "/nonexistent/scene.toml"),
            ("scene with a NUL", "scene", "a\u0000b"),
            ("schema wrong", "schema", "uwcover.deployment/2"),
            ("unknown top key", "colour", "red"),
            ("robots not a list", "robots", {"0": {}}),
            ("robots empty", "robots", []),
            ("steps negative", "steps", -1),
            ("seed a string", "seed", "1"),
            ("mission_time_s 1e300", "mission_time_s", 1e300),
            ("files_sha256 a list", "files_sha256", ["x"])]:
        dep_case("deployment values", name, mutate_json(d0, key, value))
    dep_case("deployment values", "no robots at all", {"schema": d0["schema"], "scene": d0["scene"], "robots": []},
             expect=(1,))
    dep_case("deployment files", "100k-deep nesting", "[" * 100_000 + "]" * 100_000)
    dep_case("deployment files", "not JSON", "{")
    dep_case("deployment files", "empty", "")
    dep_case("deployment files", "binary", "\x00\xff")
    dep_case("deployment files", "top level a list", "[]")
    dep_case("deployment files", "NaN r_dc", json.dumps(d0).replace('"r_dc": 50.0', '"r_dc": NaN', 1))
    dep_case("deployment files", "Infinity coordinate", json.dumps(d0).replace("30.0", "Infinity", 1))
    cases.append(Case("deployment files", "deployment missing", vf(tmp / "nope.json", "--quiet"), (2,)))
    cases.append(Case("deployment files", "deployment a directory", vf(tmp / "adir", "--scene", tiny), (2,)))
    (tmp / "robots.csv").write_text("x,y,z,r_dc\n30,30,0,1e300\n")
    cases.append(Case("deployment files", "CSV r_dc 1e300", vf(tmp / "robots.csv", "--scene", tiny), (2,)))

    # -- lies the verifier must catch: exit 1, never 0 ---------------------------------------
    placed = [r for r in d0["robots"] if r["status"] == "placed"]
    other = placed[1]["id"]
    k_other = next(k for k, r in enumerate(d0["robots"]) if r["id"] == other)
    stray = copy.deepcopy(d0)
    stray["robots"][k_other].update(position=[55.0, 55.0, 55.0], index=1, path=[])
    stray["edges"] = []
    lies = [("stray robot made a root by index 1", stray),
            ("an edge with a wrong weight", mutate_json(d0, "edges", d0["edges"] + [[0, other, 1.0]])),
            ("path starts away from its ship", mutate_json(d0, f"robots[{k_other}].path",
                                                           [[1.0, 1.0, 1.0]] + d0["robots"][k_other]["path"][1:])),
            ("ship position not the scene's", mutate_json(d0, "ships[0].position", [31.0, 30.0, 0.0])),
            ("t_arrive before t_drop",
             mutate_json(mutate_json(d0, f"robots[{k_other}].t_drop", 50.0), f"robots[{k_other}].t_arrive", 10.0)),
            ("host that does not exist", mutate_json(d0, f"robots[{k_other}].host", 999)),
            ("robot on a ship that does not exist", mutate_json(d0, f"robots[{k_other}].ship", 7)),
            ("robot moved far away", mutate_json(d0, f"robots[{k_other}].position", [59.0, 59.0, 59.0]))]
    for name, d in lies:
        dep_case("lies", name, d, expect=(1,))
    for res in ("1000", "100", "20"):
        dep_case("lies", f"--resolution {res} (coarse) refused", d0, "--resolution", res)
    dep_case("lies", "--resolution 1e-320", d0, "--resolution", "1e-320")
    dep_case("lies", "--resolution 0.001 (too many voxels)", d0, "--resolution", "0.001")
    # A changed mesh file: the run recorded its hash.
    mesh_dir = tmp / "meshcase"
    mesh_dir.mkdir(exist_ok=True)
    shutil.copy(ROOT / "scenes" / "meshes" / "rock.stl", mesh_dir / "rock.stl")
    md = set_key(doc, "obstacles", [{"type": "mesh", "file": "rock.stl", "scale": 0.5,
                                     "translate": [30.0, 30.0, 40.0]}])
    (mesh_dir / "scene.toml").write_text(scene_text(md))
    cases.append(Case("lies", "mesh file changed since the run",
                      ["sh", "-c", f"{uw_sh('run', mesh_dir / 'scene.toml', '--out', mesh_dir / 'o', '--resolution', '4', '--no-plot', '--no-record')} >/dev/null 2>&1;"
                       f" printf '\\n' >> {mesh_dir / 'rock.stl'}; exec {vf_sh(mesh_dir / 'o' / 'deployment.json', '--resolution', '4', '--quiet')}"],
                      (2,)))

    # -- interrupts and concurrency ----------------------------------------------------------
    cases.append(Case("interrupts", "Ctrl-C during a run",
                      ["sh", "-c", f"{uw_sh('run', tiny, '--out', tmp / 'out' / 'int', '--resolution', '4')} & p=$!;"
                       " sleep 2.5; kill -INT $p; wait $p"], (130, 0, 1)))
    cases.append(Case("interrupts", "second run into a held folder",
                      [PY, "-c", _hold_and_run(tmp / "out" / "held", tiny)], (2,)))
    cases += issue25_part_b(tmp, tiny, doc, dep_doc)
    try:  # part A's cases (verdict rules, consistency, the readers), when that module is there
        import importlib

        sys.path.insert(0, str(ROOT / "bench"))
        verdicts = importlib.import_module("hostile_verdicts")
    except ModuleNotFoundError as err:
        if err.name != "hostile_verdicts":
            raise
    else:
        cases += verdicts.build(tmp)
    return cases


def issue25_part_b(tmp: Path, tiny: Path, doc: dict, dep_doc: dict) -> list[Case]:
    """Issue 25, part B: limits that bound the work, exit codes for every outcome, signals."""
    import numpy as np

    from uwcover.scene.load import MAX_KEY_PARTS, MAX_OBSTACLES, MAX_SCENE_BYTES

    cases: list[Case] = []
    work = tmp / "b25"
    work.mkdir(exist_ok=True)

    def scene(name: str, text_or_doc) -> Path:
        p = work / f"{len(cases):03d}-{name}.toml"
        p.write_text(text_or_doc if isinstance(text_or_doc, str) else scene_text(text_or_doc))
        return p

    def run_scene(cls: str, name: str, text_or_doc, expect=(2,), check=None, *extra):
        p = scene(name.split()[0], text_or_doc)
        cases.append(Case(cls, name, uw("run", p, "--out", work / f"o{len(cases)}", "--resolution", "4",
                                        "--no-plot", *extra), expect, check=check))

    # -- limits that bound the work, checked before it starts -----------------------------------
    run_scene("scene limits", "scene of 3 MB (over the 2 MB limit)", "# " + "x" * (3 * 2**20) + "\n",
              check=_says("larger than the limit of 2 MB"))
    run_scene("scene limits", "one key of 1,000,000 elements", "x = [" + "0," * 1_000_000 + "]\n",
              check=_says("values or more; the limit is 250,000"))
    run_scene("scene limits", "29 million elements in 58 MB (the issue's case)",
              "x = [" + "0," * (29 * 10**6) + "]\n", check=_says("larger than the limit of 2 MB"))
    run_scene("scene limits", f"dotted key of {MAX_KEY_PARTS + 24} parts",
              "a" + ".b" * (MAX_KEY_PARTS + 24) + " = 1\n", check=_says("a dotted key of more than"))
    run_scene("scene limits", "30,000-part dotted key (18 s to parse)", "a" + ".a" * 30_000 + " = 1\n",
              check=_says("a dotted key of more than"))
    headers = "".join(f"[a{n}" + ".b" * 14 + "]\n" for n in range(16_000))
    run_scene("scene limits", "the largest allowed scene (16,000 15-part headers): parsed, refused",
              headers, check=_says("unknown key"))
    spheres = [{"type": "sphere", "center": [30.0, 30.0, 40.0], "radius": 0.5}]
    run_scene("scene limits", f"{20_000:,} small spheres", set_key(doc, "obstacles", spheres * 20_000),
              check=_says(f"the limit is {MAX_OBSTACLES:,}"))
    paper = json.loads(json.dumps(tiny_doc()))
    paper.update(workspace={"min": [0.0, 0.0, 0.0], "max": [200.0, 200.0, 200.0]}, dt=1e-4,
                 ships=[{"name": "p1", "position": [100.0, 100.0, 0.0], "robots": 50, "manifest": "paper"}])
    run_scene("scene limits", "dt = 1e-4: 1.7e6 steps a crossing, 50 robots", paper,
              check=_says("a run: raise dt"))
    fifo = work / "mesh.fifo"
    os.mkfifo(fifo)
    for name, target, words in [("a FIFO", fifo, "is a FIFO (named pipe)"),
                                ("a device", Path("/dev/null"), "is a character device"),
                                ("a directory (says so)", work, "is a directory")]:
        run_scene("scene limits", f"mesh path {name}", set_key(doc, "obstacles", [{"type": "mesh", "file": str(target)}]),
                  check=_says(words))
    for suffix in (".npy", ".npz"):
        grid = work / f"huge{suffix}"
        header = {"descr": "<f8", "fortran_order": False, "shape": (100_000, 100_000)}
        if suffix == ".npy":
            with open(grid, "wb") as f:
                np.lib.format.write_array_header_1_0(f, header)
        else:
            import zipfile

            with zipfile.ZipFile(grid, "w") as z, z.open("depth.npy", "w") as member:
                np.lib.format.write_array_header_1_0(member, header)
        run_scene("scene limits", f"{suffix} header claiming 100000 x 100000",
                  set_key(doc, "obstacles", [{"type": "heightfield", "file": str(grid), "cell": [1.0, 1.0]}]),
                  check=_says("74.5 GiB); the limit is 50,000,000 cells"))
    dep_fifo = work / "scene.fifo"
    os.mkfifo(dep_fifo)
    dep = work / "dep-fifo.json"
    dep.write_text(json.dumps({**dep_doc, "scene": str(dep_fifo)}))
    cases.append(Case("scene limits", "deployment whose scene is a FIFO (verify)",
                      vf(dep, "--resolution", "4"), (2,), check=_says("is a FIFO (named pipe)")))
    cases.append(Case("scene limits", "deployment whose scene is a FIFO (plot)",
                      uw("plot", dep, "-o", work / "f.png"), (2,), check=_says("is a FIFO (named pipe)")))

    # -- one exit code for each outcome ---------------------------------------------------------
    sphere_scene = scene("sphere", set_key(doc, "obstacles", [{"type": "sphere", "center": [30.0, 30.0, 40.0],
                                                                "radius": 5.0}]))
    fake = work / "fake-open3d" / "open3d"
    fake.mkdir(parents=True)
    (fake / "__init__.py").write_text("import os, signal, time\nos.kill(os.getpid(), signal.SIGINT)\n"
                                      "try:\n    time.sleep(0.5)\nexcept KeyboardInterrupt:\n"
                                      "    raise ImportError('initialization failed')\n")
    cases.append(Case("exit codes", "Ctrl-C during Open3D's first import",
                      _with_prelude(f"sys.path.insert(0, {str(fake.parent)!r})", "run", sphere_scene, "--out",
                                    work / "o3d", "--resolution", "4", "--no-plot"), (130,),
                      check=_says("interrupted")))
    cases.append(Case("exit codes", "Open3D missing", _with_prelude("sys.modules['open3d'] = None", "run",
                                                                    sphere_scene, "--out", work / "no3d",
                                                                    "--resolution", "4", "--no-plot"),
                      (2,), check=_says('pip install "uwcover[cpu]"')))
    run_dep = base_dep = tmp / "base" / "deployment.json"
    for name, argv in [("run", uw("run", tiny, "--out", work / "head0", "--resolution", "4")),
                       ("verify", vf(run_dep, "--resolution", "4")),
                       ("verify --json -", vf(run_dep, "--resolution", "4", "--json", "-"))]:
        # head -n 0 leaves before the command writes: the pipe is closed for sure; head -1
        # reads a line and leaves, and the command may or may not write after (0 or 141).
        for reader, expect in (("head -n 0", (141,)), ("head -1", (0, 141))):
            if reader == "head -1" and name == "run":
                argv = uw("run", tiny, "--out", work / "head1", "--resolution", "4")
            cases.append(Case("exit codes", f"{name} ... | {reader}",
                              ["bash", "-c", f"set -o pipefail; {_sh(argv)} | {reader} >/dev/null"],
                              expect, check=_no_new_tracebacks()))
    cases.append(Case("exit codes", "run --out ''", uw("run", tiny, "--out", ""), (2,),
                      check=_says("argument --out: must not be empty")))
    cases.append(Case("exit codes", "argparse error in one line", uw("run", tiny, "--resolution", "x"), (2,),
                      check=_says("uwcover run: error: argument --resolution: invalid float value: 'x' "
                                  "(try 'uwcover run --help')")))
    cases.append(Case("exit codes", "verify argparse error in one line", vf(base_dep, "--max-loc-error", "-1"), (2,),
                      check=_says("(try 'verify --help')")))
    sweep_dir = work / "sweep"
    sweep_dir.mkdir()
    (sweep_dir / "paper-open.toml").write_bytes((ROOT / "scenes" / "paper-open.toml").read_bytes())
    (sweep_dir / "s.sweep.toml").write_text('scenes = ["paper-open.toml"]\n[axes]\nseed = {count = 40}\n'
                                            'resolution = 4.0\n')
    full = ("import errno, pyarrow.parquet as pq\n"
            "def full(*a, **k):\n    raise OSError(errno.ENOSPC, 'No space left on device')\n"
            "pq.write_table = full")
    cases.append(Case("exit codes", "sweep onto a full disk (simulated)",
                      _with_prelude(full, "sweep", sweep_dir / "s.sweep.toml", "--out", sweep_dir / "full.parquet",
                                    "--workers", "0"), (2,), check=_says("No space left on device")))
    if root_available():
        disk = work / "fulldisk"
        disk.mkdir()
        if full_disk(disk):
            cases.append(Case("exit codes", "sweep onto a full disk (tmpfs)",
                              uw("sweep", sweep_dir / "s.sweep.toml", "--out", disk / "r.parquet", "--workers", "0"),
                              (2,), check=_says("No space left on device")))

    # -- signals: Ctrl-C and SIGTERM at any point, no traceback from any process -----------------
    paper_scene = ROOT / "scenes" / "paper.toml"
    cases.append(Case("signals", "SIGTERM during a run (cleanup, 143)",
                      [PY, "-c", _signal_driver(uw("run", paper_scene, "--out", work / "term"), "SIGTERM", 0.5)],
                      (143,), check=_no_staging(work / "term")))
    cases.append(Case("signals", "Ctrl-C during a sweep on 2 workers (to the whole group)",
                      [PY, "-c", _signal_driver(uw("sweep", sweep_dir / "s.sweep.toml", "--out", sweep_dir / "i.parquet",
                                                   "--workers", "2"), "SIGINT", 1.5)], (130,)))
    cases.append(Case("signals", "SIGTERM during a sweep on 2 workers (to the whole group)",
                      [PY, "-c", _signal_driver(uw("sweep", sweep_dir / "s.sweep.toml", "--out", sweep_dir / "t.parquet",
                                                   "--workers", "2"), "SIGTERM", 1.5)], (143,)))
    recorder = ("import uwcover.sinks.recording as rec\nbuilt = rec.Recorder.__init__\n"
                "def interrupted(self, *a, **k):\n    built(self, *a, **k)\n    raise KeyboardInterrupt\n"
                "rec.Recorder.__init__ = interrupted")
    cases.append(Case("signals", "Ctrl-C as the recorder starts: ends within 10 s",
                      [PY, "-c", _timed(_with_prelude(recorder, "run", tiny, "--out", work / "rec", "--resolution", "4",
                                                      "--no-plot"), 10.0)], (130,)))
    assert MAX_SCENE_BYTES == 2 * 2**20
    return cases


def _with_prelude(prelude: str, *args) -> list[str]:
    return [PY, "-c", f"import sys\n{prelude}\nfrom uwcover.cli import main\nsys.exit(main())", *map(str, args)]


def _sh(argv: list[str]) -> str:
    import shlex

    return " ".join(shlex.quote(str(a)) for a in argv)


def _says(*words: str):
    """A check: stderr's last line holds every one of ``words``."""
    def check(case, proc) -> str | None:
        err = proc.stderr.decode(errors="replace").strip()
        last = err.splitlines()[-1] if err else ""
        missing = [w for w in words if w not in last]
        return f"stderr's last line lacks {missing[0]!r}" if missing else None

    return check


def _no_new_tracebacks():
    before = set(Path(tempfile.gettempdir()).glob("uwcover-traceback-*"))

    def check(case, proc) -> str | None:
        new = set(Path(tempfile.gettempdir()).glob("uwcover-traceback-*")) - before
        err = proc.stderr.decode(errors="replace")
        if "internal error" in err:
            return f"internal error ({len(new)} new traceback files)"
        return None

    return check


def _no_staging(folder: Path):
    def check(case, proc) -> str | None:
        left = list(folder.glob(".staging-*")) if folder.is_dir() else []
        return f"left {left[0].name}" if left else None

    return check


def _signal_driver(argv: list[str], sig: str, delay: float) -> str:
    """Python code: start ``argv`` in a process group of its own, wait for its first line on
    stderr or stdout, then ``delay`` s, then send ``sig`` to the whole group (as a terminal's
    Ctrl-C reaches every process of the foreground group); pass its stderr and exit status on."""
    return (f"import os, select, signal, subprocess, sys, time\n"
            f"p = subprocess.Popen({argv!r}, stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True,"
            f" env=dict(os.environ, PYTHONUNBUFFERED='1'))\n"
            f"r, _, _ = select.select([p.stdout, p.stderr], [], [], 50)\n"
            f"time.sleep({delay})\n"
            f"os.killpg(p.pid, signal.{sig})\n"
            f"out, err = p.communicate(timeout=50)\n"
            f"sys.stderr.write(err.decode(errors='replace'))\n"
            f"sys.exit(p.returncode if p.returncode >= 0 else 128 - p.returncode)\n")


def _timed(argv: list[str], most: float) -> str:
    """Python code: run ``argv``; exit 99 if it took more than ``most`` s, else its status."""
    return (f"import subprocess, sys, time\nt = time.perf_counter()\n"
            f"p = subprocess.run({argv!r}, capture_output=True)\n"
            f"sys.stderr.write(p.stderr.decode(errors='replace'))\n"
            f"took = time.perf_counter() - t\n"
            f"sys.exit(99 if took > {most} else p.returncode)\n")


def uw_sh(*args) -> str:
    import shlex

    return " ".join(shlex.quote(a) for a in uw(*args))


def vf_sh(*args) -> str:
    import shlex

    return " ".join(shlex.quote(a) for a in vf(*args))


def _hold_and_run(folder: Path, scene: Path) -> str:
    return (f"import subprocess, sys; from uwcover.files import Publication, RUN_OUTPUTS\n"
            f"p = Publication({str(folder)!r}, RUN_OUTPUTS)\n"
            f"r = subprocess.run({uw('run', scene, '--out', folder, '--resolution', '4')!r}, capture_output=True)\n"
            f"sys.stderr.write(r.stderr.decode()); p.abort(); sys.exit(r.returncode)")


def _unchanged(*paths: Path):
    before = {p: p.read_bytes() for p in paths}

    def check(case, proc) -> str | None:
        for p, data in before.items():
            if not p.exists() or p.read_bytes() != data:
                return f"{p.name} was changed"
        for dev in ("/dev/full", "/dev/null"):
            if not Path(dev).is_char_device():
                return f"{dev} is no longer a device"
        return None

    return check


def run_case(case: Case) -> Case:
    t0 = time.perf_counter()
    env = dict(os.environ, PYTHONPATH=str(ROOT), MPLBACKEND="Agg")
    try:
        proc = subprocess.run(case.argv, capture_output=True, timeout=TIMEOUT, env=env, cwd=ROOT)
        rc, err = proc.returncode, proc.stderr.decode(errors="replace")
    except subprocess.TimeoutExpired as exc:
        rc, err, proc = None, (exc.stderr or b"").decode(errors="replace"), None
    wall = time.perf_counter() - t0
    problem = None
    if rc is None:
        problem = f"hang: no exit within {TIMEOUT:g} s"
    elif "Traceback (most recent call last)" in err:
        problem = "traceback"
    elif rc not in case.expect:
        problem = f"exit {rc}, expected {'/'.join(map(str, case.expect))}"
    elif case.check is not None:
        problem = case.check(case, proc)
    last = err.strip().splitlines()[-1][:160] if err.strip() else ""
    case.result = {"rc": rc, "wall": wall, "problem": problem, "stderr": last}
    return case


# -- kills: a run killed at any point leaves the previous complete run as it was -------------

def snapshot(folder: Path) -> dict[str, tuple[int, bytes]]:
    """Each output of a run folder: (inode, bytes)."""
    from uwcover.files import RUN_OUTPUTS

    return {n: ((folder / n).stat().st_ino, (folder / n).read_bytes())
            for n in RUN_OUTPUTS if (folder / n).exists()}


def complete(folder: Path, seed: int) -> str | None:
    """Why the run folder is not one whole run of ``seed`` (None when it is)."""
    import warnings

    import rerun as rr

    from uwcover.files import RUN_OUTPUTS

    missing = [n for n in RUN_OUTPUTS if not (folder / n).exists()]
    if missing:
        return f"missing {missing}"
    try:
        dep = json.loads((folder / "deployment.json").read_text())
        json.loads((folder / "verdict.json").read_text())
    except ValueError as err:
        return f"half a JSON file: {err}"
    if dep.get("seed") != seed:
        return f"deployment of seed {dep.get('seed')}, not {seed}"
    if not (folder / "figure.png").read_bytes().endswith(b"IEND\xaeB`\x82"):
        return "figure.png is cut short"
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            rr.chunk.RrdReader(str(folder / "recording.rrd"))
    except Exception as err:  # noqa: BLE001
        return f"recording.rrd is not whole: {err}"
    return None


def kill_trials(n: int, work: Path, scene: Path, *, seed: int = 0, log=print) -> list[str]:
    """``n`` runs into one folder, each killed (SIGKILL or SIGINT, alternately) after a random
    delay; after each, the folder (as the next run finds it) must hold the previous complete
    run untouched, or, if the run got to publish, the new one whole. Returns the problems."""
    import random
    import signal

    from uwcover.files import RUN_OUTPUTS, Publication

    rng = random.Random(seed)
    out = work / "runs"
    env = dict(os.environ, PYTHONPATH=str(ROOT), MPLBACKEND="Agg")
    first = subprocess.run(uw("run", scene, "--out", out, "--resolution", "4", "--seed", "1"),
                           capture_output=True, env=env, timeout=120)
    if first.returncode not in (0, 1):
        return [f"the first run failed: {first.stderr.decode()[-300:]}"]
    current, current_seed = snapshot(out), 1
    problems = []
    t_run = None
    for k in range(n):
        sig = signal.SIGKILL if k % 2 == 0 else signal.SIGINT
        run_seed = k + 2
        t0 = time.perf_counter()
        proc = subprocess.Popen(uw("run", scene, "--out", out, "--resolution", "4", "--seed", str(run_seed)),
                                stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=env)
        if t_run is None:  # the first one runs whole: its length spreads the kills over a run
            proc.wait(timeout=120)
            t_run = time.perf_counter() - t0
            delay = None
        else:
            delay = rng.uniform(0.05, 1.05) * t_run
            time.sleep(delay)
            proc.send_signal(sig)
        _, err = proc.communicate(timeout=120)
        err = err.decode(errors="replace")
        Publication(out, RUN_OUTPUTS).abort()  # what the next run does first: recover, clean up
        now = snapshot(out)
        what = "ran whole" if delay is None else f"{sig.name} after {delay:.2f} s"
        if "Traceback" in err:
            problems.append(f"run {k}: {what}: a traceback")
        if now == current:
            verdict = "previous run intact"
        elif all(now.get(f, (None,))[0] != current.get(f, (None,))[0] for f in RUN_OUTPUTS):
            why = complete(out, run_seed)
            verdict = "new run published whole" if why is None else f"BROKEN: {why}"
            if why is None:
                current, current_seed = now, run_seed
            else:
                problems.append(f"run {k}: {what}: {why}")
        else:
            verdict = "BROKEN: two runs mixed"
            problems.append(f"run {k}: {what}: the folder mixes two runs")
        if list(out.glob(".staging-*")) or (out / ".ready").exists():
            problems.append(f"run {k}: {what}: staging left after recovery")
        log(f"run {k:2d}: {what:24s} exit {proc.returncode:4d}  {verdict}")
    return problems


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--jobs", type=int, default=max(1, min(4, os.cpu_count() or 1)))
    p.add_argument("--only", help="run only cases whose class or name holds this word")
    p.add_argument("--list", action="store_true", help="list the cases and exit")
    p.add_argument("-v", "--verbose", action="store_true", help="print every case")
    p.add_argument("--kill", type=int, metavar="N", help="instead: N runs killed at random points")
    args = p.parse_args()
    if args.kill:
        with tempfile.TemporaryDirectory(prefix="uwcover-kill-") as work:
            (Path(work) / "tiny.toml").write_text(TINY)
            problems = kill_trials(args.kill, Path(work), Path(work) / "tiny.toml")
        for line in problems:
            print("WRONG ", line)
        print(f"{args.kill} runs killed: {len(problems)} problems")
        return 1 if problems else 0
    tmp = Path(tempfile.mkdtemp(prefix="uwcover-hostile-"))
    try:
        cases = build(tmp)
        if args.only:
            cases = [c for c in cases if args.only in c.cls or args.only in c.name]
        if args.list:
            for c in cases:
                print(f"{c.cls:18s} {c.name}")
            return 0
        t0 = time.perf_counter()
        with ThreadPoolExecutor(args.jobs) as pool:
            done = list(pool.map(run_case, cases))
        wall = time.perf_counter() - t0
    finally:
        for m in ("full", "ro", "b25/fulldisk"):
            if (tmp / m).is_mount():
                subprocess.run(["umount", tmp / m])
        shutil.rmtree(tmp, ignore_errors=True)
    classes: dict[str, dict] = {}
    for c in done:
        row = classes.setdefault(c.cls, {"cases": 0, "exit 2": 0, "verdict 0/1": 0, "130/141/143": 0,
                                         "traceback": 0, "hang": 0, "wrong": 0})
        row["cases"] += 1
        r = c.result
        if r["problem"] is None:  # 130 Ctrl-C, 141 a closed stdout, 143 SIGTERM
            key = "exit 2" if r["rc"] == 2 else "130/141/143" if r["rc"] in (130, 141, 143) else "verdict 0/1"
            row[key] += 1
        elif r["problem"] == "traceback":
            row["traceback"] += 1
        elif r["problem"].startswith("hang"):
            row["hang"] += 1
        else:
            row["wrong"] += 1
    cols = ["cases", "exit 2", "verdict 0/1", "130/141/143", "traceback", "hang", "wrong"]
    print("| class | " + " | ".join(cols) + " |")
    print("|---|" + "---|" * len(cols))
    total = {k: 0 for k in cols}
    for name, row in classes.items():
        print(f"| {name} | " + " | ".join(str(row[k]) for k in cols) + " |")
        for k in cols:
            total[k] += row[k]
    print("| **all** | " + " | ".join(str(total[k]) for k in cols) + " |")
    slowest = max(done, key=lambda c: c.result["wall"])
    print(f"\n{len(done)} cases in {wall:.0f} s ({args.jobs} at a time); slowest {slowest.result['wall']:.1f} s "
          f"({slowest.name})")
    bad = [c for c in done if c.result["problem"]]
    for c in bad:
        print(f"WRONG  {c.cls}: {c.name}: {c.result['problem']}  [{c.result['stderr']}]")
    if args.verbose:
        for c in done:
            print(f"{c.result['rc']!s:>4}  {c.result['wall']:5.1f} s  {c.cls}: {c.name}  [{c.result['stderr']}]")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
