"""The package as a user gets it: the sdist, the wheel built from it, and that wheel installed
in a fresh venv outside the repository, running a bundled scene from another folder. The
fixtures ``dist`` and ``venv`` live in tests/conftest.py (tests/test_readme_examples.py uses
them too; they are built once per run).

The venv gets uwcover alone from the wheel (``--no-deps``); numpy, Open3D, Rerun and pytest come
from this environment's site-packages through a ``.pth`` line written after the install, so the
test downloads nothing but the build backend (``python -m build``'s isolated environment).
"""
from __future__ import annotations

import json
import subprocess
import tarfile
import textwrap
import tomllib
import zipfile
from pathlib import Path

import pytest

from tests.conftest import ROOT, _env, run_in
from uwcover import bundled

pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning")


def test_the_sdist_has_what_rebuilds_and_tests_it(dist):
    with tarfile.open(dist["sdist"]) as tar:
        names = {n.split("/", 1)[1] for n in tar.getnames() if "/" in n}
    for need in ("pyproject.toml", "setup.py", "MANIFEST.in", "README.md", "tests/conftest.py",
                 "tests/verify/conftest.py", "tests/verify/vcases.py", "scenes/paper.toml",
                 "scenes/meshes/rock.stl", "scenes/grids/georgia.npz", "uwcover/_version.py",
                 "uwcover_verify_plugin.py", "uwcover_verify/schemas/verdict-1.schema.json",
                 "verify/__init__.py", "mkdocs.yml", "CHANGELOG.md", "docs/reference.md"):
        assert need in names, need
    assert {n for n in names if n.startswith("tests/verify/test_")}, "tests/verify/ is missing"
    assert not [n for n in names if "__pycache__" in n or n.endswith((".pyc", ".rrd"))]


def test_the_wheel_carries_the_scenes_and_one_plugin(dist):
    with zipfile.ZipFile(dist["wheel"]) as whl:
        names = set(whl.namelist())
        (meta,) = [n for n in names if n.endswith(".dist-info/METADATA")]
        metadata = whl.read(meta).decode()
        (eps,) = [n for n in names if n.endswith(".dist-info/entry_points.txt")]
        entry_points = whl.read(eps).decode()
    scenes = {p.relative_to(ROOT / "scenes").as_posix() for p in (ROOT / "scenes").rglob("*")
              if p.is_file() and p.suffix != ".py" and "__pycache__" not in p.parts}
    assert {f"uwcover/scenes/{s}" for s in scenes} <= names
    assert not [n for n in names if n.startswith("uwcover/scenes/") and n.endswith(".py")]
    assert "uwcover/schemas/deployment-1.schema.json" in names and "uwcover_verify/schemas/verdict-1.schema.json" in names
    assert {"verify/__init__.py", "verify/__main__.py", "uwcover_verify/check.py"} <= names
    assert {"uwcover/py.typed", "uwcover_verify/py.typed"} <= names   # PEP 561: typed packages
    assert "[pytest11]\nuwcover_verify = uwcover_verify_plugin" in entry_points
    version = {}
    exec((ROOT / "uwcover" / "_version.py").read_text(), version)
    assert f"\nVersion: {version['__version__']}\n" in metadata
    requires = [line for line in metadata.splitlines() if line.startswith("Requires-Dist:")]
    # Open3D only through an extra: installing uwcover never puts a second build over a user's.
    assert all("extra ==" in r for r in requires if "open3d" in r)
    assert [r for r in requires if "open3d-cpu" in r and 'extra == "cpu"' in r]
    assert [r for r in requires if r.startswith("Requires-Dist: open3d>=") and 'extra == "open3d"' in r]
    # rerun-sdk pinned to 0.41 everywhere: the dependency, and the notebook extra's widget.
    (rerun,) = [r for r in requires if "rerun-sdk" in r and "extra ==" not in r]
    assert "<0.42" in rerun and ">=0.41" in rerun
    (widget,) = [r for r in requires if "rerun-sdk[notebook]" in r]
    assert "<0.42" in widget and ">=0.41" in widget and 'extra == "notebook"' in widget


def test_pyproject_pins_and_extras():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    assert not [d for d in project["dependencies"] if d.startswith("open3d")]
    assert set(project["optional-dependencies"]) >= {"cpu", "open3d", "study", "site", "test"}
    assert project["dynamic"] == ["version"]
    assert project["entry-points"]["pytest11"] == {"uwcover_verify": "uwcover_verify_plugin"}


def test_the_installed_wheel_runs_a_bundled_scene_from_another_folder(venv, tmp_path):
    where = run_in(venv, ["-c", "import json, uwcover, verify, verify.check, uwcover.bundled as b; print(json.dumps("
                                "{'uwcover': uwcover.__file__, 'verify': verify.check.__file__, "
                                "'names': b.names(), "
                                "'scene': str(b.resolve('paper-open'))}))"], cwd=tmp_path)
    assert where.returncode == 0, where.stderr
    got = json.loads(where.stdout)
    for key in ("uwcover", "verify", "scene"):
        assert Path(got[key]).is_relative_to(venv), (key, got[key])
        assert not Path(got[key]).is_relative_to(ROOT), (key, got[key])
    assert got["names"] == bundled.names()
    scene = Path(got["scene"])
    assert scene.read_bytes() == (ROOT / "scenes" / "paper-open.toml").read_bytes()
    done = run_in(venv, ["-m", "uwcover", "run", str(scene), "--no-record", "--no-plot", "--resolution", "4",
                         "--out", "out"], cwd=tmp_path)
    # 0 or 1 is a verdict (the run's own tests judge it); 2 or a traceback is a broken install.
    assert done.returncode in (0, 1) and not done.stderr, done.stdout[-2000:] + done.stderr[-2000:]
    deployment = json.loads((tmp_path / "out" / "deployment.json").read_text())
    assert deployment["schema"] == "uwcover.deployment/1" and len(deployment["robots"]) == 50
    verdict = json.loads((tmp_path / "out" / "verdict.json").read_text())
    assert verdict["passed"] is (done.returncode == 0) and verdict["checks"]["coverage"]["status"] == "pass"
    listing = subprocess.run([str(venv / "bin" / "uwcover"), "scenes"], cwd=tmp_path, capture_output=True,
                             text=True, env=_env(), timeout=120)
    if listing.returncode == 0:  # once the scenes command is registered
        assert [line.split()[0] for line in listing.stdout.splitlines()] == bundled.names()


def test_a_local_verify_module_does_not_break_an_unrelated_suite(venv, tmp_path):
    """pytest imports uwcover's plugin in every run of the environment: a project with its own
    verify.py keeps working, and the assert_no_holes fixture still finds uwcover's verifier
    (the package uwcover_verify, which the local module cannot hide)."""
    # One pytest run of both files (each run is a fresh interpreter importing the plugin, a
    # few seconds): the project's own test passes beside one that imports uwcover, collected
    # first (test_fixture.py), so neither the plugin nor uwcover may take the name verify.
    (tmp_path / "verify.py").write_text("def check(x):\n    return x == 1\n")
    (tmp_path / "test_mine.py").write_text(textwrap.dedent("""
        import verify

        def test_uses_its_own_verify():
            assert verify.check(1)
    """))
    (tmp_path / "test_fixture.py").write_text(textwrap.dedent("""
        import pytest
        from uwcover.deployment import Deployment, RobotRecord
        from uwcover.scene import parse_scene

        SCENE = parse_scene({"name": "box", "workspace": {"min": [0, 0, 0], "max": [20, 20, 20]},
                             "ships": [{"position": [10, 10, 0], "robots": 1,
                                        "manifest": [{"r_dc": 5.0, "speed": 1.0}]}]})

        def test_holes(assert_no_holes):
            assert_no_holes(Deployment(robots=[RobotRecord(id=0, r_dc=18.0, position=[10, 10, 10])]),
                            SCENE, resolution=2.0)
            with pytest.raises(AssertionError, match="1 holes"):
                assert_no_holes(Deployment(robots=[RobotRecord(id=0, r_dc=8.0, position=[10, 10, 10])]),
                                SCENE, resolution=2.0)
    """))
    done = run_in(venv, ["-m", "pytest", "-v", "-p", "no:cacheprovider"], cwd=tmp_path)
    assert done.returncode == 0 and "2 passed" in done.stdout, done.stdout[-3000:] + done.stderr[-3000:]
    assert "test_mine.py::test_uses_its_own_verify PASSED" in done.stdout
