from __future__ import annotations

import os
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


_TOKEN = pytest.StashKey[str]()


def pytest_configure(config):
    # The session's mark (tests/processes.py) goes into os.environ before collection, so the
    # modules that copy os.environ at import (tests/test_exit_codes.py's ENV) pass it on too.
    # Each xdist worker marks its own session.
    from tests import processes

    config.stash[_TOKEN] = processes.mark_session()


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
