"""The engine keeps its robots where a robot's body fits (its own geometry,
:class:`uwcover.sim.body.Body`): at least ``sensing.body_radius`` from rock and below the sea
surface by as much. Known answers on a box of rock and a plate under 0.2 m of water; and the
repair loop stops paying robots for rounds that leave the failing water as it was."""
from __future__ import annotations

import numpy as np
import pytest

from uwcover import pipeline
from uwcover.scene import parse_scene
from uwcover.sim.engine import Body, Engine


def _scene(obstacles, ships=((2.0, 4.0, 0.0),), hi=(20.0, 8.0, 6.0), robots=8, r_dc=6.0, body=0.5, **extra):
    data = {
        "name": "thin", "seed": 3,
        "workspace": {"min": [0.0, 0.0, 0.0], "max": list(hi)},
        "ships": [{"name": f"s{k}", "position": list(p), "robots": robots,
                   "manifest": [{"r_dc": r_dc, "speed": 1.0}]} for k, p in enumerate(ships)],
        "obstacles": obstacles,
        "sensing": {"body_radius": body},
    }
    data.update(extra)
    return parse_scene(data=data)


BOX = [{"type": "box", "min": [10.0, -1.0, 2.0], "max": [21.0, 9.0, 7.0]}]
PLATE = [{"type": "box", "min": [10.0, -1.0, 0.2], "max": [21.0, 9.0, 7.0]}]


def test_the_body_fits_where_rock_and_surface_are_a_radius_away():
    body = Body(_scene(BOX))
    pts = np.array([[5.0, 4.0, 1.0],      # 1 m deep, 5 m from rock
                    [5.0, 4.0, 0.3],      # 0.3 m under the surface
                    [9.7, 4.0, 3.0],      # 0.3 m from the box's face x = 10
                    [9.4, 4.0, 3.0],      # 0.6 m from it
                    [12.0, 4.0, 1.6]])    # 0.4 m over the box's top z = 2
    assert body.clearance(pts, surface=True) == pytest.approx([1.0, 0.3, 0.3, 0.6, 0.4], abs=1e-5)
    assert body.fits(pts, surface=True).tolist() == [True, False, False, True, False]
    # The engine's default: rock alone (open water under the surface is a robot position).
    assert body.fits(pts).tolist() == [True, True, False, True, False]
    # A target 0.1 m from the face, from a host 5 m off: back along the segment in 0.25 m
    # steps to the first point 0.5 m clear, 0.5..0.75 m from the face.
    back = body.pull_back(np.array([4.9, 4.0, 3.0]), np.array([9.9, 4.0, 3.0]))
    assert 9.25 <= back[0] <= 9.5 and back[1:] == pytest.approx([4.0, 3.0])
    assert body.pull_back(np.array([4.9, 4.0, 3.0]), np.array([6.0, 4.0, 3.0]))[0] == 6.0
    assert Body(_scene(BOX, body=0.0)).fits(pts).all()


def test_the_engine_sends_no_robot_into_water_thinner_than_its_body():
    """Over the plate (x > 10) the water is 0.2 m deep: no target lies there, nor anywhere
    rock is nearer than the body's radius. The root's frontierPoints without a body include
    targets over the plate; with one, exactly those whose targets are that near rock are
    closed."""
    eng = Engine(_scene(PLATE, robots=20))
    eng.run()
    targets = np.array([r.target for r in eng.robots if r.status == "placed" and r.host is not None])
    assert len(targets) >= 3
    assert eng.body.fits(targets).all() and (targets[:, 0] < 10.0).all()
    roots = []
    for b in (0.0, 0.5):
        e = Engine(_scene(PLATE, ships=((8.0, 4.0, 0.0),), robots=1, body=b))
        e.run()
        roots.append(e.robots[0])
    loose, tight = roots
    gone = loose.frontier & ~tight.frontier
    assert not (tight.frontier & ~loose.frontier).any() and gone.any()
    body = Body(_scene(PLATE))
    ends = loose.pos + (loose.r_dc - 3.0) * loose.dirs      # margin 3 m
    assert not body.fits(ends[gone]).any() and body.fits(ends[tight.frontier]).all()
    assert (ends[gone][:, 0] > 10.0 - 0.5).all()          # over the plate, or at its edge


def test_failing_volume_counts_reachable_holes_over_the_tolerance():
    from types import SimpleNamespace as N

    holes = N(holes=[N(reachable=True, volume_m3=5.0), N(reachable=False, volume_m3=7.0),
                     N(reachable=True, volume_m3=0.5)])
    v = N(holes=holes, los_holes=None, inputs={"hole_tolerance_m3": 1.0})
    assert pipeline.failing_volume(v, False) == 5.0
    assert pipeline.failing_volume(v, True) == 0.0
