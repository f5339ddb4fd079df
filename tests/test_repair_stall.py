"""The repair loop pays robots for progress: rounds that send robots and leave the failing
water no smaller stop the run after :data:`uwcover.pipeline.STALL_ROUNDS` of them, with the
reason in words. A stand-in engine and verifier (known volumes per round) drive
:func:`uwcover.pipeline.deploy`."""
from __future__ import annotations

from types import SimpleNamespace as N

import numpy as np

from uwcover import pipeline
from uwcover.scene import parse_scene

SCENE = {
    "name": "stall", "seed": 1,
    "workspace": {"min": [0.0, 0.0, 0.0], "max": [20.0, 20.0, 20.0]},
    "ships": [{"name": "s", "position": [10.0, 10.0, 0.0], "robots": 100,
               "manifest": [{"r_dc": 10.0, "speed": 1.0}]}],
}


def _holes(volume: float):
    hole = N(reachable=True, volume_m3=volume, centroid=(5.0, 5.0, 5.0))
    return N(holes=[hole], centres=np.array([[5.0, 5.0, 5.0]]), component=np.array([0]),
             cells=np.array([[5, 5, 5]]))


def _run(monkeypatch, volumes):
    """Deploy with line-of-sight holes of ``volumes[k]`` m^3 after round k (round 0: the
    engine's run); each repair round sends 2 robots."""
    verdicts = iter(volumes)

    class Engine:
        def __init__(self, scene, recorder, sensors=None):
            self.dep = N(ships=[N(dropped=1, robots=100)], robots=[], status="complete")

        def run(self):
            return self.dep

        def repair(self, points, **kw):
            self.dep.ships[0].dropped += 2
            return self.dep

    def verify(result, say, resolution, progress=None, coarse=False, client=None, observed=None):
        v = next(verdicts)
        return N(passed=v == 0, holes=N(holes=[]), los_holes=_holes(v),
                 los_witness=None, grid=N(voxel_volume=1.0), inputs={"hole_tolerance_m3": 0.0},
                 failed_checks=["los_coverage"], reach=None)

    monkeypatch.setattr(pipeline, "Engine", Engine)
    monkeypatch.setattr(pipeline, "World", lambda scene: None)
    monkeypatch.setattr(pipeline, "Sensors", lambda *a, **k: None)
    monkeypatch.setattr(pipeline, "_verify", verify)
    monkeypatch.setattr(pipeline, "summary", lambda dep, wall: "")
    # No reachable geometric holes: every round is a line-of-sight round.
    return pipeline.deploy(parse_scene(data=SCENE), repair_rounds=20)


def test_rounds_that_leave_the_shadow_as_it_was_stop_the_run(monkeypatch):
    res = _run(monkeypatch, [100.0, 60.0, 60.0, 60.0, 59.5, 10.0])
    assert pipeline.STALL_ROUNDS == 2
    # Round 1 takes 100 -> 60; rounds 2 and 3 leave 60: the run stops after round 3, not 20.
    assert len(res.rounds) == 3
    assert res.stopped.startswith("no progress: repair rounds 2-3 sent 4 robots and left 60.0 m^3")


def test_less_than_a_voxel_less_is_no_progress_and_progress_resets_the_count(monkeypatch):
    res = _run(monkeypatch, [100.0, 60.0, 59.5, 40.0, 40.0, 39.2, 0.0])
    # 60 -> 59.5 is under a voxel (1 m^3): a stalled round; 40 resets; 40, 39.2 stall again.
    assert len(res.rounds) == 5 and res.stopped.startswith("no progress: repair rounds 4-5")


def test_a_run_that_keeps_gaining_is_not_stopped(monkeypatch):
    res = _run(monkeypatch, [100.0, 80.0, 60.0, 40.0, 20.0, 0.0])
    assert res.stopped == "verified" and len(res.rounds) == 5
