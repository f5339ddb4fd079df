"""After a break, the neighbours regenerate their frontierPoints by the arrival's rule: in the
box and where a robot's body fits at the target (``frontiers.has_room``), not in the box alone."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from uwcover.pipeline import load
from uwcover.sim.engine import Engine

SCENES = Path(__file__).resolve().parents[1] / "scenes"


def _open_after_breaks(fits_nowhere: bool) -> int:
    """The frontierPoints open on the placed robots after eight of paper-open's robots break
    at the end of a run (none was open before)."""
    engine = Engine(load(SCENES / "paper-open.toml"))
    engine.run()
    assert engine.body.radius == 0.5
    placed = [r for r in engine.robots if r.status == "placed"]
    assert not any(r.frontier.any() for r in placed)
    if fits_nowhere:
        engine.body.fits = lambda points: np.zeros(len(points), dtype=bool)
    engine.failures.break_robots([r.id for r in placed[2:10]], engine.t)
    return sum(int(r.frontier.sum()) for r in engine.robots if r.status == "placed")


def test_a_break_opens_frontierpoints_only_where_the_body_fits():
    # Open water: the body fits everywhere, and the breaks open frontierPoints.
    assert _open_after_breaks(fits_nowhere=False) > 0
    # The same run and breaks with a body that fits nowhere: none may open.
    assert _open_after_breaks(fits_nowhere=True) == 0
