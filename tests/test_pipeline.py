"""uwcover/pipeline.py: the run wired as a library (load, deploy with repair, hole points, outputs)."""
from __future__ import annotations

import json
from types import SimpleNamespace

import numpy as np
import pytest

from tests.conftest import ROOT, small_scene
from uwcover import pipeline
from uwcover.sim.engine import Engine
from uwcover.sim.sensors import Sensors

OPEN = ROOT / "scenes" / "paper-open.toml"


def test_repair_through_the_library_closes_the_hole_the_literal_run_leaves():
    scene = pipeline.load(OPEN).with_(seed=1, **{"sensing.wall_probes": False})
    plain = pipeline.deploy(scene, resolution=2.0, repair=False)
    assert plain.passed is False and plain.verdict.failed_checks == ["coverage", "los_coverage"]
    assert plain.stopped == "not repaired"
    fixed = pipeline.deploy(scene, resolution=2.0)
    assert fixed.passed is True and fixed.stopped == "verified"
    assert [(r.line_of_sight, r.robots_sent) for r in fixed.rounds] == [(False, 1)]
    placed = lambda res: sum(r.status == "placed" for r in res.deployment.robots)  # noqa: E731
    assert placed(fixed) == placed(plain) + 1


def test_literal_turns_every_departure_off():
    scene = pipeline.load(OPEN).with_(seed=1)
    literal = pipeline.deploy(scene, resolution=2.0, literal=True)
    assert literal.literal and not literal.scene.sensing.wall_probes
    assert not literal.scene.policy.correct_arrival and not literal.scene.faults.relink
    assert literal.rounds == [] and literal.stopped in ("verified", "not repaired")


def test_repair_needs_the_verifier():
    with pytest.raises(ValueError, match="verify=True"):
        pipeline.deploy(small_scene(), verify=False)


def test_hole_points_nearest_centroid_first_then_farthest():
    """Two holes: a reachable 4-voxel bar and an unreachable one; 3 points a hole at most."""
    centres = np.array([[0.0, 0, 0], [1, 0, 0], [2, 0, 0], [3, 0, 0], [9, 9, 9]])
    holes = SimpleNamespace(centres=centres, component=np.array([0, 0, 0, 0, 1]),
                            holes=[SimpleNamespace(reachable=True, centroid=(1.4, 0.0, 0.0)),
                                   SimpleNamespace(reachable=False, centroid=(9.0, 9.0, 9.0))])
    verdict = SimpleNamespace(holes=holes, los_holes=None)
    np.testing.assert_array_equal(pipeline.hole_points(verdict, per_hole=3), [[1, 0, 0], [3, 0, 0], [0, 0, 0]])
    assert pipeline.hole_points(verdict, line_of_sight=True).shape == (0, 3)


class _Walled:
    """A world where every segment is blocked: no sonar ray reaches its boundary point."""

    def __init__(self, scene):
        self.lo = np.array(scene.workspace.min, float)
        self.hi = np.array(scene.workspace.max, float)

    def segments_clear(self, a, b):
        return np.zeros(len(np.asarray(a).reshape(-1, 3)), dtype=bool)

    def segment_free_fraction(self, a, b):
        return np.zeros(len(np.asarray(a).reshape(-1, 3)))

    def clip_into_workspace(self, a, b):
        return np.clip(b, self.lo, self.hi)


def test_the_engine_takes_its_world_through_the_sensors():
    scene = small_scene()
    dep = Engine(scene, sensors=Sensors(_Walled(scene), scene.noise, np.random.default_rng(0))).run()
    assert dep.status == "complete" and dep.frontier_left == 0
    assert [s.dropped for s in dep.ships] == [1]  # the first robot sees no free boundary point


def test_run_until_stops_in_simulated_time_and_resumes_to_the_same_record():
    scene = small_scene()
    whole = Engine(scene).run()
    engine = Engine(scene)
    part = engine.run(until=200.0)
    assert engine.t <= 200.0 and sum(s.dropped for s in part.ships) < sum(s.dropped for s in whole.ships)
    assert engine.run().to_json() == whole.to_json()


def test_write_outputs_writes_what_it_says(tmp_path):
    result = pipeline.deploy(pipeline.load(OPEN), resolution=4.0)
    written = pipeline.write_outputs(result, tmp_path / "out", plot=False)
    assert written == [tmp_path / "out" / "deployment.json", tmp_path / "out" / "verdict.json"]
    assert json.loads(written[1].read_text())["passed"] == result.passed


def test_wall_probes_close_the_wall_holes_of_the_open_scene():
    """paper-open at 1 m, seeds 0-4: Algorithm 1 with the paper's Q leaves a hole at a wall in
    3 of them; with the wall probes (the default) none is left, repair off in both."""
    base = pipeline.load(OPEN)
    def passed(seed, probes):
        scene = base.with_(seed=seed, **{"sensing.wall_probes": probes})
        return pipeline.deploy(scene, repair=False).verdict.checks["coverage"].status == "pass"
    assert [passed(s, True) for s in range(5)] == [True] * 5
    # At most 3 of the 5 pass without the probes: the seeds after the second that fails
    # cannot change that, so they are not run (a verified run at 1 m each).
    failed = 0
    for s in range(5):
        failed += not passed(s, False)
        if failed == 2:
            break
    assert failed == 2
