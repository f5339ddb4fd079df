from __future__ import annotations

import fcntl
import os
import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path

import pytest
from hypothesis import settings

from uwcover.scene import load_scene, parse_scene

# CI replays the same examples every run (a failure there is reproducible); a developer's run
# explores new ones.
settings.register_profile("ci", derandomize=True, database=None)
if os.environ.get("CI"):
    settings.load_profile("ci")

ROOT = Path(__file__).resolve().parents[1]
SCENES = ROOT / "scenes"


# The package as a user gets it (tests/test_packaging.py, tests/test_readme_examples.py): the
# sdist and wheel, built once per test run, and a fresh venv with the wheel installed.

def _env() -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if not k.startswith(("PYTHON", "VIRTUAL_ENV"))}
    env["PYTHONDONTWRITEBYTECODE"] = "1"
    return env


#: What a clone does not have: history, environments, outputs and build leftovers.
NOT_IN_A_CLONE = {".git", ".venv", "runs", "build", "dist", ".pytest_cache", ".hypothesis", ".import_linter_cache"}


def _checkout_copy(where: Path) -> Path:
    """The checkout as a clone would have it, at ``where``. The build runs there, not in the
    checkout: its sdist step rewrites uwcover.egg-info in the source tree, which a test in
    another xdist worker may be reading (pytester lists the entry points of sys.path)."""
    def skip(folder: str, names: list[str]) -> set[str]:
        if Path(folder) != ROOT:
            return set()
        return {n for n in names if n in NOT_IN_A_CLONE or n.endswith(".egg-info")
                or (ROOT / n / "pyvenv.cfg").exists()}

    return Path(shutil.copytree(ROOT, where, ignore=skip))


def _once(tmp_path_factory, name: str) -> tuple[Path, bool]:
    """A folder of this test run shared by every xdist worker, and whether it is still to be
    made. The caller holds the lock (see :func:`_made_once`) while it makes it."""
    base = tmp_path_factory.getbasetemp()
    root = base.parent if os.environ.get("PYTEST_XDIST_WORKER") else base  # parent: this run's, every worker's
    return root / name, not (root / name / ".done").exists()


class _made_once:
    """``with _made_once(tmp_path_factory, "dist") as (folder, todo):`` the first worker to
    come makes ``folder`` (``todo`` true) while the others wait on the lock; then every one
    uses it. A failed make leaves no ``.done``: the next worker tries again."""

    def __init__(self, tmp_path_factory, name: str):
        self.factory, self.name = tmp_path_factory, name

    def __enter__(self) -> tuple[Path, bool]:
        folder, _ = _once(self.factory, self.name)
        self.lock = open(folder.parent / f"{self.name}.lock", "w")
        fcntl.flock(self.lock, fcntl.LOCK_EX)
        folder, todo = _once(self.factory, self.name)
        if todo:
            shutil.rmtree(folder, ignore_errors=True)
            folder.mkdir()
        self.folder = folder
        return folder, todo

    def __exit__(self, kind, value, tb) -> None:
        if kind is None:
            (self.folder / ".done").touch()
        self.lock.close()


@pytest.fixture(scope="session")
def dist(tmp_path_factory) -> dict[str, Path]:
    """``python -m build``: the sdist, then the wheel built from the sdist; once per test run
    (every xdist worker uses the same files)."""
    with _made_once(tmp_path_factory, "dist") as (folder, todo):
        out = folder / "out"
        if todo:
            _build(folder / "checkout" / "uwcover", out)
    (sdist,) = out.glob("uwcover-*.tar.gz")
    (wheel,) = out.glob("uwcover-*.whl")
    return {"sdist": sdist, "wheel": wheel}


def _build(where: Path, out: Path) -> None:
    src = _checkout_copy(where)
    done = subprocess.run([sys.executable, "-m", "build", "--outdir", str(out), str(src)],
                          capture_output=True, text=True, env=_env(), timeout=300)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]


@pytest.fixture(scope="session")
def venv(dist, tmp_path_factory) -> Path:
    """A fresh venv with the wheel installed, this environment's packages behind it; once per
    test run. Tests run in it from their own folders and must not change it."""
    with _made_once(tmp_path_factory, "venv") as (folder, todo):
        where = folder / "v"
        if todo:
            _make_venv(where, dist["wheel"])
    return where


def _make_venv(where: Path, wheel: Path) -> None:
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(where)], check=True, timeout=120)
    python = where / "bin" / "python"
    done = subprocess.run([sys.executable, "-m", "pip", "--python", str(python), "install", "--quiet",
                           "--no-deps", "--no-index", "--no-cache-dir", str(wheel)],
                          capture_output=True, text=True, env=_env(), timeout=300)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    site = subprocess.run([str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                          capture_output=True, text=True, check=True).stdout.strip()
    # After the install, so pip never sees this environment's own (editable) uwcover.
    Path(site, "_uwcover_test_deps.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")


def run_in(venv: Path, args: list[str], cwd: Path, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run([str(venv / "bin" / "python"), *args], cwd=cwd, capture_output=True, text=True,
                          env=_env(), timeout=timeout)


_TOKEN = pytest.StashKey[str]()

#: The longest modules, longest first (summed test time, measured on `make test`). `make test`
#: hands whole modules to the xdist workers in collection order (--dist loadscope
#: --no-loadscope-reorder); xdist's own order (most tests first) left the modules of one
#: long test (tests/test_kill.py, the plans of tests/test_fitted.py) for the end, one worker
#: running them while the other idled. Longest first, the last modules given out are short
#: and the two workers end together. Every other module keeps its place after these.
#: tests/test_fixtures.py comes early and tests/test_blueprint.py well after it: the first
#: fits paper-open's plan into the run's cache (uwcover.cache), the second then reads it
#: instead of waiting on the entry's lock.
LONGEST_FIRST = (
    "tests/verify/test_verify_body.py", "tests/test_new_scenes.py", "tests/test_repair_relay.py",
    "tests/verify/test_verify_blocks.py",
    "tests/test_cli.py", "tests/test_engine.py", "tests/test_fixtures.py", "tests/test_kill.py",
    "tests/test_packaging.py", "tests/test_signals.py", "tests/test_estimate.py",
    "tests/test_shell_conventions.py", "tests/test_figure.py", "tests/test_fitted.py",
    "tests/test_live_viewer.py", "tests/test_readme_examples.py", "tests/test_policy_greedy.py",
    "tests/test_sweep.py", "tests/test_blueprint.py", "tests/verify/test_verify_cull.py",
    "tests/test_hostile.py", "tests/test_honest_limits.py", "tests/verify/test_verify_body_refined.py",
    "tests/test_docs.py", "tests/verify/test_certify.py", "tests/test_cove.py", "tests/test_notebook.py",
    "tests/test_limits_work.py", "tests/test_pipeline.py", "tests/verify/test_verify_cli.py",
    "tests/test_engine_links.py", "tests/verify/test_verify_distributed.py",
)


def pytest_collection_modifyitems(config, items):
    """The modules of :data:`LONGEST_FIRST` first, in its order; the tests of each module in
    their own order (a stable sort by module)."""
    rank = {m: i for i, m in enumerate(LONGEST_FIRST)}
    items.sort(key=lambda item: rank.get(item.nodeid.split("::", 1)[0], len(rank)))


def pytest_configure(config):
    # The session's mark (tests/processes.py) goes into os.environ before collection, so the
    # modules that copy os.environ at import (tests/test_exit_codes.py's ENV) pass it on too.
    # Each xdist worker marks its own session.
    from tests import processes

    config.stash[_TOKEN] = processes.mark_session()


@pytest.fixture(scope="session", autouse=True)
def plans_cached_for_this_run_alone(tmp_path_factory):
    """Plans kept on disk (uwcover.cache) in a folder of this run, shared by its workers and
    the processes its tests start: never the user's cache, never an earlier run's (make
    test-portable must make its plans again under its own BLAS settings)."""
    base = tmp_path_factory.getbasetemp()
    root = base.parent if os.environ.get("PYTEST_XDIST_WORKER") else base
    os.environ["UWCOVER_CACHE"] = str(root / "uwcover-cache")
    yield


@pytest.fixture(scope="session", autouse=True)
def no_process_outlives_the_session(pytestconfig):
    """Fails the run (an error at teardown of this worker's last test, exit status 1) when a
    process the tests started is still running at the end, after killing it: a leaked viewer
    or Dask worker would outlive `make test`, parented to init, and hold its port and files."""
    from tests import processes

    yield
    left = processes.started_here(pytestconfig.stash[_TOKEN])
    if left:
        names = [processes.describe(p) for p in left]
        processes.kill_all(left)
        pytest.fail("still running at the end of the session (started by any test of this worker, "
                    "not only the last; killed now):\n  " + "\n  ".join(names), pytrace=False)


@pytest.fixture(scope="session")
def paper_scene():
    return load_scene(SCENES / "paper.toml")


@pytest.fixture(scope="session")
def paper_run(paper_scene):
    """The paper scene's deployment and every event, run once per test session."""
    from uwcover.sim.engine import run

    events = []
    return run(paper_scene, events.append), events


def small_scene(**overrides):
    """A 160 m cube, one ship with the paper's robots, the paper's Q."""
    data = {
        "name": "small",
        "seed": 4,
        "workspace": {"min": [0, 0, 0], "max": [160, 160, 160]},
        "ships": [{"position": [40, 40, 0], "robots": 40}],
        "sensing": {"steps": 36},
    }
    data.update(overrides)
    return parse_scene(data)


def window_crossings(points) -> list:
    """Where the polyline ``points: (k, 3)`` crosses the narrow passage's wall plane x = 100
    (``scenes/narrow-passage.toml``), as ``(y, z)`` pairs [m]."""
    import numpy as np

    pts = np.asarray(points, dtype=float)
    out = []
    for a, b in zip(pts[:-1], pts[1:]):
        if (a[0] - 100) * (b[0] - 100) < 0:
            x = a + (100 - a[0]) / (b[0] - a[0]) * (b - a)
            out.append((x[1], x[2]))
    return out


def through_the_window(points) -> bool:
    """Every crossing of the wall is inside its 12 m window (y and z in [44, 56])."""
    return all(44 <= y <= 56 and 44 <= z <= 56 for y, z in window_crossings(points))
