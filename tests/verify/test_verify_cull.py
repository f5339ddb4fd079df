"""Line-of-sight culling: the rays it skips could not have been blocked, so the seen voxels
and the holes are exactly those of casting every ray; and it skips most of them."""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

import uwcover_verify as verify
import vcases
from uwcover.scene import load_scene
from uwcover_verify.cover import covered_mask
from uwcover_verify.geometry import Obstacles
from uwcover_verify.grid import make_grid
from uwcover_verify.sight import seen_mask


def both(sc, centers, radii, h):
    grid = make_grid(sc.workspace.min, sc.workspace.max, h)
    obs = Obstacles.from_scene(sc)
    free = ~obs.solid_grid(grid)
    cov = covered_mask(grid, centers, radii)
    return seen_mask(grid, free, cov, centers, radii, obs, cull=False), \
        seen_mask(grid, free, cov, centers, radii, obs, cull=True)


@pytest.fixture(scope="module")
def paper():
    from uwcover.sim.engine import run

    from uwcover.pipeline import LITERAL

    # The paper's Algorithm 1 alone (0.2's defaults close the wall hole these tests need).
    sc = load_scene(vcases.ROOT / "scenes" / "paper.toml").with_(**LITERAL)
    return sc, run(sc)


def test_paper_scene_culled_equals_every_ray_at_2_m(paper):
    sc, dep = paper
    (every, s_every), (culled, s_culled) = both(sc, dep.positions(), dep.radii(), 2.0)
    assert np.array_equal(every, culled)
    # Six spheres: 26 robots would cast about 0.9 M rays; culling leaves about 1.5 % of them.
    assert s_every.rays > 800_000 and s_culled.rays < 0.02 * s_every.rays
    assert s_culled.robots_without_rays == s_every.robots_without_rays == 6
    v_every = verify.check(dep, sc, resolution=2.0, cull=False)
    v_culled = verify.check(dep, sc, resolution=2.0)
    # 6 line-of-sight holes at 2 m (11 before the refinement near the spheres joined some).
    assert v_culled.los_holes.holes == v_every.los_holes.holes and len(v_every.los_holes.holes) == 6
    assert np.array_equal(v_culled.los_holes.cells, v_every.los_holes.cells)
    every_json, culled_json = v_every.to_json(), v_culled.to_json()
    for v in (every_json, culled_json):   # the one figure that differs, by design
        v["checks"]["los_coverage"]["figures"].pop("rays_cast")
    assert every_json == culled_json


@pytest.mark.parametrize("name, fraction", [("rocks", 0.1), ("narrow-passage", 0.2)])
def test_mesh_and_box_scenes_culled_equals_every_ray(name, fraction):
    """Rock meshes (balls), a seabed box and a wall (triangles): same voxels, few rays."""
    from uwcover.sim.engine import run

    sc = load_scene(vcases.ROOT / "scenes" / f"{name}.toml")
    dep = run(sc)
    (every, s_every), (culled, s_culled) = both(sc, dep.positions(), dep.radii(), 3.0)
    assert np.array_equal(every, culled)
    assert s_every.rays > 10_000 and s_culled.rays < fraction * s_every.rays


def test_seabed_walls_outside_the_workspace_are_not_culling_shapes():
    sc = load_scene(vcases.ROOT / "scenes" / "rocks.toml")
    obs = Obstacles.from_scene(sc)
    lo, hi = np.array(sc.workspace.min), np.array(sc.workspace.max)
    balls, radii, tris = obs.cull_shapes(lo + 1, hi - 1)
    # The seabed box's top face lies at z = 150, the workspace's floor: no segment reaches it.
    assert len(tris) == 0
    # Two boulders and an arch split in two (the arch's legs): four balls, none seabed-sized.
    assert len(radii) == 4 and radii.max() < 35


def test_culling_shapes_hold_every_triangle():
    sc = vcases.scene(hi=(40, 40, 40), ships=((0, 0, 0),),
                      obstacles=[vcases.sphere((20, 20, 20), 8.0), vcases.box((2, 30, 5), (38, 32, 35))])
    obs = Obstacles.from_scene(sc)
    centres, radii, tris = obs.cull_shapes((0, 0, 0), (40, 40, 40))
    # The sphere is one ball of its own radius plus the float32 slack; the box its 12 faces.
    assert len(radii) == 1 and radii[0] == pytest.approx(8.0 + obs.cull_slack, abs=1e-9)
    assert len(tris) == 12
    v, f = obs.vertices[0], obs.faces[0]
    d = np.linalg.norm(v[f] - centres[0], axis=2)
    assert np.all(d <= radii[0])


coord = st.floats(-4, 24, allow_nan=False)
obstacle = st.one_of(
    st.builds(lambda c, r: vcases.sphere(c, r), st.tuples(coord, coord, coord), st.floats(0.5, 7)),
    st.builds(lambda a, s: vcases.box(a, np.array(a) + np.array(s)),
              st.tuples(coord, coord, coord), st.tuples(*[st.floats(0.3, 9)] * 3)),
)


def _clear_of_ship(o: dict) -> bool:
    """The ship sits at the origin: keep obstacles clear of it."""
    if o["type"] == "sphere":
        return np.linalg.norm(np.asarray(o["center"])) > o["radius"] + 0.1
    return not all(lo - 0.1 <= 0 <= hi + 0.1 for lo, hi in zip(o["min"], o["max"]))


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
# A robot a subnormal distance under the surface: the cone's far root overflowed once.
@example(obstacles=[vcases.sphere((0.0, 0.0, 0.0), 1.0), vcases.sphere((0.0, 17.0, 0.0), 4.0)],
         robots=[(0.0, 0.0, 6.1945649588074975e-307, 13.0)], h=1.0)
@given(obstacles=st.lists(obstacle, min_size=1, max_size=4),
       robots=st.lists(st.tuples(coord, coord, coord, st.floats(1, 25)), min_size=1, max_size=6),
       h=st.floats(0.7, 2.5))
def test_random_scenes_culled_equals_every_ray(obstacles, robots, h):
    """Robots anywhere: in and around obstacles, touching them, outside the workspace."""
    sc = vcases.scene(hi=(20, 20, 20), ships=((0, 0, 0),), obstacles=[o for o in obstacles if _clear_of_ship(o)])
    centers = np.array([r[:3] for r in robots])
    radii = np.array([r[3] for r in robots])
    (every, s_every), (culled, s_culled) = both(sc, centers, radii, h)
    assert np.array_equal(every, culled)
    assert s_culled.rays <= s_every.rays
