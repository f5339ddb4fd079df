"""The verdict in Rerun: read the .rrd back and find each hole, link and segment logged."""
from __future__ import annotations

import numpy as np
import pytest
import rerun as rr

import uwcover_verify as verify
import vcases
from tests.rrd import chunks_by_entity, column
from uwcover_verify.record import log_verdict, write_recording


@pytest.fixture
def verdict():
    # A tube with a gap between two spheres (one hole), a one-way link 0 -> 2, robot 1 out
    # of everyone's reach, and robot 2's path through a rock.
    sc = vcases.scene(hi=(60, 10, 10), ships=((10, 5, 5),), obstacles=[vcases.box((28, 0.5, 0.5), (29, 2, 2))])
    dep = vcases.deployment([(10, 5, 5), (50, 5, 5), (20, 5, 5)], [22.0, 16.0, 5.0],
                            paths=[[], [], [(10, 5, 0), (28.5, 1.2, 1.2)]])
    return sc, verify.check(dep, sc, resolution=1.0, los=True)


def test_log_verdict_logs_every_finding(verdict, tmp_path):
    sc, v = verdict
    path = tmp_path / "v.rrd"
    write_recording(path, v, sc)
    ent = chunks_by_entity(path)
    assert {"scene/workspace", "scene/obstacles/0", "scene/robots", "verify/holes/components",
            "verify/holes/voxels", "verify/los_holes/components", "verify/links/one_way",
            "verify/robots/unreached", "verify/paths/unsafe", "verify/summary"} <= set(ent)
    # One box per hole component, at its bounding box.
    half = np.array(column(ent["verify/holes/components"], "Boxes3D:half_sizes")).reshape(-1, 3)
    assert len(half) == len(v.holes.holes) >= 1
    h = v.holes.holes[0]
    assert half[0] * 2 == pytest.approx(np.subtract(h.bbox_max, h.bbox_min), abs=1e-4)
    # One box per hole voxel.
    centres = np.array(column(ent["verify/holes/voxels"], "Boxes3D:centers")).reshape(-1, 3)
    assert len(centres) == len(v.holes.cells)
    assert np.sort(centres, axis=0) == pytest.approx(np.sort(v.holes.centres, axis=0), abs=1e-4)
    # The one-way link: the 22 m robot reaches the 5 m one 10 m away, which cannot answer.
    strips = column(ent["verify/links/one_way"], "LineStrips3D:strips")
    assert v.links.one_way().tolist() == [[0, 2]]
    assert np.array(strips).reshape(-1, 3).tolist() == [[10, 5, 5], [20, 5, 5]]
    unreached = np.array(column(ent["verify/robots/unreached"], "Points3D:positions")).reshape(-1, 3)
    assert unreached.tolist() == [[50.0, 5.0, 5.0]]
    unsafe = column(ent["verify/paths/unsafe"], "LineStrips3D:strips")
    assert len(unsafe) == len(v.path_failures) == 2      # into the rock and out of it


def test_log_verdict_into_another_stream_under_a_prefix(verdict, tmp_path):
    sc, v = verdict
    path = tmp_path / "run.rrd"
    rec = rr.RecordingStream("uwcover", recording_id="run")
    rec.save(str(path))
    rec.set_time("sim_time", duration=12.0)
    log_verdict(rec, v, prefix="world/verify")
    rec.flush()
    rec.disconnect()
    ent = chunks_by_entity(path)
    assert "world/verify/holes/components" in ent and "verify/holes/components" not in ent
    summary = column(ent["world/verify/summary"], "TextLog:text")
    assert summary == [v.summary()]
