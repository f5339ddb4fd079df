"""Hostile cases of issue 25, part A, for ``bench/hostile.py``: no wrong PASS, one rule for
every verdict. ``build(tmp)`` returns one :class:`hostile.Case` per item:

- coarse voxels refused by every entry point (sweep, estimate, the pytest helper, the Python
  API) as ``verify`` refuses them: exit 2, the same words;
- the pytest helper enforces line of sight by default: a shadowed deployment fails (exit 1);
- consistency catches a record that lies (``dropped`` one too many, ten extra ``in_ship``
  robots sharing an index, ``edges = []`` where the geometry gives links): exit 1, never 0;
- the robot limit on deployments and CSVs, the byte limit, duplicate keys, a 5000-digit
  integer and a lone surrogate: exit 2; a CSV with a byte order mark: a verdict;
- a sweep of a billion seeds: exit 2 at once.

    python bench/hostile_verdicts.py     # these cases alone, with hostile.py's judge
"""
from __future__ import annotations

import copy
import json
import re
import subprocess
import sys
from pathlib import Path

BENCH = Path(__file__).resolve().parent
for where in (str(BENCH), str(BENCH.parent)):
    if where not in sys.path:
        sys.path.insert(0, where)
from hostile import PY, Case, uw, vf  # noqa: E402  (bench/hostile.py: the case format)
from tests.scene_files import tiny_doc, to_toml  # noqa: E402

#: The words of the coarse refusal, whoever says it.
COARSE_WORDS = "voxels are coarser than a quarter of the smallest r_dc"


def _says(*words: str):
    """A check: stderr's last line holds every one of ``words`` and stderr is one line."""
    def check(case, proc) -> str | None:
        err = proc.stderr.decode(errors="replace").strip()
        if len(err.splitlines()) != 1:
            return f"{len(err.splitlines())} lines on stderr, not one"
        missing = [w for w in words if w not in err]
        return f"stderr lacks {missing[0]!r}" if missing else None

    return check


def _fails(check_name: str):
    """A check: the summary on stdout fails ``check_name`` (not only some other check)."""
    def check(case, proc) -> str | None:
        out = proc.stdout.decode(errors="replace")
        return None if f"  {check_name:<13} FAIL" in out else f"{check_name} did not fail"

    return check


def _python(code: str) -> list[str]:
    """A script judged by its exit: 2 for CoarseResolution, 1 for AssertionError, 0 for a pass."""
    wrapped = ("import sys\nfrom uwcover_verify.resolution import CoarseResolution\ntry:\n"
               + "".join(f"    {line}\n" for line in code.strip().splitlines())
               + "except CoarseResolution as err:\n    print(err, file=sys.stderr); sys.exit(2)\n"
               "except AssertionError as err:\n    print(str(err).splitlines()[0], file=sys.stderr); "
               "sys.exit(1)\n")
    return [PY, "-c", wrapped]


def build(tmp: Path) -> list[Case]:
    """Every case of part A, with its files made under ``tmp / "verdicts"``."""
    tmp = tmp / "verdicts"
    tmp.mkdir(parents=True, exist_ok=True)
    scene = tmp / "scene.toml"
    doc = tiny_doc("verdicts", robots=25)
    doc["ships"][0]["manifest"] = [{"r_dc": 24.0, "speed": 1.0}]   # a few robots, a few links
    scene.write_text(to_toml(doc))
    base = tmp / "base"
    proc = subprocess.run(uw("run", scene, "--out", base, "--resolution", "4", "--no-plot", "--no-record"),
                          capture_output=True, timeout=300)
    if proc.returncode not in (0, 1):
        raise SystemExit(f"the base run failed:\n{proc.stderr.decode()}")
    good = json.loads((base / "deployment.json").read_text())
    good["scene"] = str(scene.resolve())
    cases: list[Case] = []

    def dep_file(name: str, doc_or_text) -> Path:
        p = tmp / f"{len(cases):02d}-{name}"
        if isinstance(doc_or_text, bytes):
            p.write_bytes(doc_or_text)
        else:
            p.write_text(doc_or_text if isinstance(doc_or_text, str) else json.dumps(doc_or_text))
        return p

    # -- 1. coarse voxels: one rule, one message -------------------------------------------
    sweep = tmp / "coarse.sweep.toml"
    sweep.write_text(f'scenes = ["{scene}"]\n[axes]\nseed = {{count = 3}}\nresolution = 100\n')
    cases.append(Case("verdict rule", "sweep resolution = 100 refused",
                      uw("sweep", sweep, "--out", tmp / "coarse.parquet"), (2,),
                      check=_says(COARSE_WORDS, "axes.resolution")))
    cases.append(Case("verdict rule", "estimate --resolution 100 refused",
                      uw("estimate", scene, "--seeds", "1", "--resolution", "100"), (2,),
                      check=_says(COARSE_WORDS)))
    cases.append(Case("verdict rule", "verify --resolution 100 refused",
                      vf(base / "deployment.json", "--resolution", "100", "--quiet"), (2,),
                      check=_says(COARSE_WORDS)))
    load = (f"from uwcover import deployment as dio\nfrom uwcover.pipeline import load\n"
            f"dep = dio.read({str(base / 'deployment.json')!r})\nscene = load({str(scene)!r})\n")
    cases.append(Case("verdict rule", "assert_no_holes(resolution=100) refused",
                      _python(load + "import uwcover_verify\nuwcover_verify.assert_no_holes(dep, scene, "
                              "resolution=100)"), (2,), check=_says(COARSE_WORDS)))
    cases.append(Case("verdict rule", "verify.check(resolution=100) refused",
                      _python(load + "import verify\nverify.check(dep, scene, resolution=100)"), (2,),
                      check=_says(COARSE_WORDS)))
    cases.append(Case("verdict rule", "uwcover.deploy(resolution=100) refused",
                      _python(load + "import uwcover\nuwcover.deploy(scene, resolution=100)"), (2,),
                      check=_says(COARSE_WORDS)))

    # -- 2. the pytest helper enforces line of sight, as run does ------------------------------
    shadow = ("from uwcover.deployment import Deployment, RobotRecord\nfrom uwcover.scene import parse_scene\n"
              "import uwcover_verify\n"
              "scene = parse_scene({'name': 'shadow', 'workspace': {'min': [0, 0, 0], 'max': [40, 40, 40]}, "
              "'ships': [{'position': [5, 5, 0], 'robots': 1, 'manifest': [{'r_dc': 80.0, 'speed': 1.0}]}], "
              "'obstacles': [{'type': 'box', 'min': [15, 15, 15], 'max': [25, 25, 25]}]})\n"
              "dep = Deployment(robots=[RobotRecord(id=0, r_dc=80.0, position=[5, 5, 5])])\n"
              "uwcover_verify.assert_no_holes(dep, scene, resolution=2.0)")
    cases.append(Case("verdict rule", "assert_no_holes sees a shadow by default",
                      _python(shadow), (1,), check=_says("holes at resolution 2 m")))

    # -- 3. consistency catches a record that lies -------------------------------------------
    lies = []
    d = copy.deepcopy(good)
    gone = max((r for r in d["robots"] if r["status"] == "placed"), key=lambda r: r["index"])["id"]
    d["robots"] = [r for r in d["robots"] if r["id"] != gone]
    d["edges"] = [e for e in d["edges"] if gone not in e[:2]]
    lies.append(("ship's dropped one more than its robots out", d))
    d = copy.deepcopy(good)
    top = max(r["id"] for r in d["robots"])
    d["robots"] += [{"id": top + 1 + k, "r_dc": 24.0, "ship": 0, "index": 21, "status": "in_ship"}
                    for k in range(10)]
    lies.append(("ten extra in_ship robots sharing index 21", d))
    d = copy.deepcopy(good)
    d["edges"] = []
    lies.append(("edges = [] where the geometry gives links", d))
    for name, d in lies:
        cases.append(Case("verdict lies", name, vf(dep_file("lie.json", d), "--resolution", "4", "--quiet",
                                                    "--no-los"), (1,), check=_fails("consistency")))

    # -- 4. robots, bytes and JSON a reader cannot trust ---------------------------------------
    many = {"schema": good["schema"], "scene": good["scene"],
            "robots": [{"id": k, "r_dc": 24.0, "position": [30.0, 30.0, 10.0]} for k in range(600_050)]}
    cases.append(Case("verdict limits", "deployment of 600,050 robots refused",
                      vf(dep_file("many.json", many), "--resolution", "4", "--quiet"), (2,),
                      check=_says("robots: more than 100,000 robots")))
    csv = dep_file("big.csv", "x,y,z,r_dc\n" + "30,30,10,24\n" * 200_000)
    cases.append(Case("verdict limits", "CSV of 200,000 rows refused",
                      vf(csv, "--scene", scene, "--resolution", "4", "--quiet"), (2,),
                      check=_says("200,001 lines of robots")))
    cases.append(Case("verdict limits", "verify /dev/urandom stops at the byte limit",
                      vf("/dev/urandom", "--scene", scene, "--quiet"), (2,),
                      check=_says("larger than the limit of 256 MB")))
    text = json.dumps(good)
    cases.append(Case("verdict limits", "duplicate JSON key refused",
                      vf(dep_file("dup.json", text.replace('"status": ', '"status": "complete", "status": ', 1)),
                         "--resolution", "4", "--quiet"), (2,), check=_says("status: given twice")))
    cases.append(Case("verdict limits", "5000-digit integer refused",
                      vf(dep_file("digits.json", re.sub(r'"seed": -?[0-9]+', '"seed": ' + "7" * 5000, text, count=1)),
                         "--resolution", "4", "--quiet"), (2,), check=_says("seed: ", "5,000 digits")))
    cases.append(Case("verdict limits", "lone surrogate refused",
                      vf(dep_file("surrogate.json", text.replace('"name": "', '"name": "\\ud800', 1)),
                         "--resolution", "4", "--quiet"), (2,), check=_says("surrogate")))
    bom = "\ufeffx,y,z,r_dc\n" + "".join(f"{r['position'][0]},{r['position'][1]},{r['position'][2]},{r['r_dc']}\n"
                                         for r in good["robots"] if r["status"] == "placed")
    cases.append(Case("verdict limits", "CSV with a byte order mark read",
                      vf(dep_file("bom.csv", bom.encode("utf-8")), "--scene", scene, "--resolution", "4",
                         "--quiet"), (0, 1)))

    # -- 5. sweep task count --------------------------------------------------------------------
    billion = tmp / "billion.sweep.toml"
    billion.write_text(f'scenes = ["{scene}"]\n[axes]\nseed = {{count = 1000000000}}\n')
    cases.append(Case("verdict limits", "sweep of a billion seeds refused",
                      uw("sweep", billion, "--out", tmp / "billion.parquet"), (2,),
                      check=_says("more than 100,000 tasks")))
    return cases


def main() -> int:
    import shutil
    import tempfile
    from concurrent.futures import ThreadPoolExecutor

    from hostile import run_case

    tmp = Path(tempfile.mkdtemp(prefix="uwcover-verdicts-"))
    try:
        cases = build(tmp)
        with ThreadPoolExecutor(2) as pool:
            done = list(pool.map(run_case, cases))
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    bad = [c for c in done if c.result["problem"]]
    for c in done:
        mark = "WRONG" if c.result["problem"] else "ok   "
        print(f"{mark} {c.result['rc']!s:>4} {c.result['wall']:5.1f} s  {c.cls}: {c.name}"
              + (f"  [{c.result['problem']}; {c.result['stderr']}]" if c.result["problem"] else ""))
    print(f"{len(done)} cases, {len(bad)} wrong")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
