from __future__ import annotations

from pathlib import Path

import pytest

from uwcover.scene import load_scene, parse_scene

ROOT = Path(__file__).resolve().parents[1]
SCENES = ROOT / "scenes"


@pytest.fixture(scope="session")
def paper_scene():
    return load_scene(SCENES / "paper.toml")


@pytest.fixture(scope="session")
def paper_run(paper_scene):
    """The paper scene's deployment and every event, run once per test session."""
    from uwcover.engine import run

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
