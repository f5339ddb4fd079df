"""Reachability with a body, and unobservable water: known answers on small scenes.

A robot is a ball of ``sensing.body_radius``; the verifier's robot positions are free voxels
holding a sample (centre or sub-box centre, three halvings) at least ``t = max(0, b - rho / 8)``
from every obstacle surface and the sea surface (``rho``: half the voxel diagonal, 0.866 m at
1 m), flooded from the drop points (``verify.reach``; known answers of the refined rule in
``test_verify_body_refined.py``). With a 2 m body on 1 m voxels, ``t = 1.892`` m: a slit 2 m
wide (every point at most 1 m from a wall) seals, one 5 m wide (2.5 m from both walls) does
not. Water in reachable components that no
reachable position sees within the fleet's largest range is unobservable: set apart from the
holes, reported, never failed (``verify.sight.unobservable_cells``).
"""
from __future__ import annotations

import functools
import json
import math

import jsonschema
import numpy as np
import pytest

import uwcover_verify as verify
import vcases
from uwcover_verify.reach import erosion_radius, robot_positions
from uwcover_verify.geometry import Obstacles
from uwcover_verify.grid import make_grid
from uwcover_verify.sight import observer_offsets

SCHEMA = json.loads((vcases.ROOT / "uwcover_verify/schemas/verdict-1.schema.json").read_text())
HI = (40.0, 20.0, 20.0)
SHIP = ((5.0, 10.0, 0.0),)


def wall_with_slit(width: float) -> list[dict]:
    """A wall 4 m thick across x = 18..22, whole height, open only in a slit of ``width`` [m]
    about y = 10 (every z)."""
    return [vcases.box((18, -1, -1), (22, 10 - width / 2, 21)),
            vcases.box((18, 10 + width / 2, -1), (22, 21, 21))]


def far_side(v) -> np.ndarray:
    """Reachable positions beyond the wall (x > 22)."""
    cells = v.reach.cells()
    return cells[v.grid.centres(cells)[:, 0] > 22]


def test_the_erosion_radius_is_the_body_less_an_eighth_of_half_the_voxel_diagonal():
    assert erosion_radius(2.0, (1, 1, 1)) == pytest.approx(2 - math.sqrt(3) / 16, abs=1e-12)
    assert erosion_radius(0.05, (1, 1, 1)) == 0.0          # below the samples' resolution
    assert erosion_radius(0.5, (0.25, 0.25, 0.25)) == pytest.approx(0.5 - math.sqrt(3) / 64, abs=1e-12)


def test_a_slit_narrower_than_the_body_seals_the_far_side():
    sc = vcases.scene(hi=HI, ships=SHIP, obstacles=wall_with_slit(2.0), body_radius=2.0)
    v = verify.check(vcases.deployment([(5, 10, 0)], [10.0]), sc, resolution=1.0, los=False)
    f = v.checks["reachability"].figures
    assert f["erosion_m"] == pytest.approx(2 - math.sqrt(3) / 16, abs=1e-12)
    assert len(far_side(v)) == 0
    # The water beyond is still one free component with the near side (the slit's voxels are
    # free): reachable water, but no robot position there.
    assert f["unreachable_pockets"] == 0
    assert f["robot_positions_volume_m3"] < f["reachable_volume_m3"]


def test_a_slit_wider_than_the_body_lets_it_through():
    sc = vcases.scene(hi=HI, ships=SHIP, obstacles=wall_with_slit(5.0), body_radius=2.0)
    v = verify.check(vcases.deployment([(5, 10, 0)], [10.0]), sc, resolution=1.0, los=False)
    far = far_side(v)
    assert len(far) > 0
    # Beyond the wall every voxel with a sample 1.892 m or more from the wall is one.
    assert v.reach.contains(v.grid.cell_of(np.array([[30.5, 10.5, 10.5]])))[0]


def test_without_a_body_the_narrow_slit_is_a_way_in():
    sc = vcases.scene(hi=HI, ships=SHIP, obstacles=wall_with_slit(2.0), body_radius=0.0)
    v = verify.check(vcases.deployment([(5, 10, 0)], [10.0]), sc, resolution=1.0, los=False)
    assert len(far_side(v)) > 0 and v.checks["reachability"].figures["erosion_m"] == 0.0


def test_a_robot_beyond_a_slit_it_cannot_pass_fails_reachability():
    sc = vcases.scene(hi=HI, ships=SHIP, obstacles=wall_with_slit(2.0), body_radius=2.0)
    v = verify.check(vcases.deployment([(5, 10, 0), (30, 10, 10)], [10.0, 10.0]), sc, resolution=1.0,
                     los=False)
    reach = v.checks["reachability"]
    assert reach.status == "fail"
    assert reach.where == [{"robot": 1, "position": [30.0, 10.0, 10.0],
                            "problem": "placed in free water no ship can reach"}]


@pytest.mark.parametrize("angle", [0.0, 17.0, 45.0])
def test_erosion_never_seals_a_passage_the_body_fits_through(tmp_path, angle):
    """The rule's guarantee on a slit just wide enough for the body (2 b + 1 mm), in a wall
    at a slant: with ``t = b - rho / 8`` the far side stays reachable; with ``t = b``
    (erosion by the body itself, which the samples cannot resolve) it would be sealed at some
    angle. Here b = 1 m on 1 m voxels: t = 0.892 m."""
    import trimesh

    b = 1.0
    a = math.radians(angle)
    n = np.array([math.cos(a), math.sin(a), 0.0])
    obstacles = []
    for k, (z0, z1) in enumerate(((-1.0, 10 - b - 0.0005), (10 + b + 0.0005, 21.0))):
        # The slab 18.5 <= x . n <= 21.5, z0 <= z <= z1, wide enough to cross the box.
        box = trimesh.creation.box(extents=(3.0, 160.0, z1 - z0))
        rot = trimesh.transformations.rotation_matrix(a, (0, 0, 1))
        box.apply_transform(rot)
        box.apply_translation(20.0 * n + np.array([0.0, 0.0, (z0 + z1) / 2]))
        box.export(tmp_path / f"slab{k}.stl")
        obstacles.append({"type": "mesh", "file": f"slab{k}.stl"})
    sc = vcases.scene(hi=(40, 40, 20), ships=((5, 5, 0),), obstacles=obstacles, body_radius=b,
                      path=tmp_path / "slit.toml")
    v = verify.check(vcases.deployment([(5, 5, 0)], [10.0]), sc, resolution=1.0, los=False)
    cells = v.reach.cells()
    assert (v.grid.centres(cells) @ n > 23.0).any()


def test_robot_positions_per_slab_are_the_whole_grids():
    sc = vcases.scene(hi=HI, ships=SHIP, obstacles=wall_with_slit(2.0), body_radius=2.0)
    grid = make_grid(sc.workspace.min, sc.workspace.max, 1.0)
    obs = Obstacles.from_scene(sc)
    t = erosion_radius(2.0, grid.spacing)
    whole = robot_positions(grid, obs, ~obs.solid_grid(grid), t)
    win = grid.window(17, 23)
    part = robot_positions(win, obs, ~obs.solid_grid(win), t)
    assert np.array_equal(whole[17:23], part)


def test_slabs_give_the_whole_grids_verdict_with_a_body():
    sc = vcases.scene(hi=HI, ships=SHIP, obstacles=wall_with_slit(2.0), body_radius=2.0)
    dep = vcases.deployment([(5, 10, 0), (12, 10, 10), (30, 10, 10)], [10.0, 10.0, 10.0])
    one = verify.check(dep, sc, resolution=1.0)
    for block in (20 * 20, 3 * 20 * 20, 7 * 20 * 20):
        many = verify.check(dep, sc, resolution=1.0, block_voxels=block)
        assert many.blocks > 1
        assert json.dumps(many.to_json()) == json.dumps(one.to_json())
        assert np.array_equal(many.reach.packed(), one.reach.packed())


# -- unobservable water ------------------------------------------------------------------------


def ridge_scene(body_radius: float = 2.0):
    """A ridge (x = 18..22, y = 0..14, whole height) with water behind it, reachable round its
    end (y > 14)."""
    return vcases.scene(hi=HI, ships=SHIP, obstacles=[vcases.box((18, -1, -1), (22, 14, 21))],
                        body_radius=body_radius)


def test_observable_water_behind_a_ridge_still_fails():
    """Robots only in front of the ridge: the water behind it is reachable (round the ridge's
    end) and a robot there would see it, so line of sight fails; the film along the ridge's
    back (closer to it than t, so no robot position) is searched and found observable."""
    sc = ridge_scene()
    pts = [(5, 10, 0)] + [(x, y, z) for x in (6.0, 14.0) for y in (4.0, 12.0) for z in (5.0, 15.0)]
    v = verify.check(vcases.deployment(pts, [14.0] * len(pts)), sc, resolution=1.0)
    los = v.checks["los_coverage"]
    assert not v.passed and los.status == "fail"
    biggest = max((h for h in v.los_holes.holes if h.reachable), key=lambda h: h.volume_m3)
    assert biggest.centroid[0] > 22 and biggest.centroid[1] < 14
    assert v.observability["candidate_voxels"] > 0
    assert v.observability["volume_m3"] == 0.0 and not v.unobservable.holes
    assert los.figures["unobservable_volume_m3"] == 0.0


def pocket_scene(body_radius: float = 2.0):
    """A room (inside x = 28..38, y = 2..12, z = 5..15) in a block of rock at x = 24..40,
    open to the water only through a duct 2 m square, narrower than the 4 m robot: leg 1 runs
    in from the block's west face along x (y = 13..15, z = 9..11, x = 24..34), leg 2 turns
    south into the room (x = 32..34, y = 12..13). A straight line through leg 1 falls at most
    2 m in y over its 8 m before the turn, so it reaches y >= 12.625 at x = 33.5: leg 2's
    voxel centres (y = 12.5) and the room are hidden from everything outside. The block's
    top lies DZ = 5 m under the surface: water a 4 m robot fits in (2 * 1.892 m) above it.
    (The z values below are given from the block's top, 3 m, then moved DZ - 3 down.)"""

    def B(lo, hi):
        return vcases.box((lo[0], lo[1], lo[2] + DZ - 3), (hi[0], hi[1], hi[2] + DZ - 3))
    solid = [
        B((24, -1, 3), (41, 2, 17)),                    # south of the room
        B((24, 2, 3), (28, 12, 17)),                    # its west wall
        B((28, 2, 3), (41, 12, 5)), B((28, 2, 15), (41, 12, 17)),   # floor and ceiling
        B((38, 2, 5), (41, 12, 15)),                    # east wall
        # The north wall (y = 12..16) round the duct.
        B((24, 12, 3), (41, 16, 9)), B((24, 12, 11), (41, 16, 17)),
        B((24, 15, 9), (41, 16, 11)), B((24, 12, 9), (32, 13, 11)), B((34, 12, 9), (41, 15, 11)),
    ]
    return vcases.scene(hi=(40, 30, 20 + DZ - 3), ships=((5, 15, 0),), obstacles=solid, body_radius=body_radius)


DZ = 5.0
AXIS = (22.5, 14.0, 10.0 + DZ - 3)   # just outside the duct, on its axis: it sees all of leg 1


def pocket_robots(sc=None):
    """Robots of 14 m range on a 4 m lattice over the reachable robot positions of the 2 m
    body's pocket scene (found by a first check with the root alone), the root at the ship,
    and one on the duct's axis (the same robots whatever ``sc``)."""
    return np.array(_pocket_robots())


@functools.lru_cache(maxsize=1)
def _pocket_robots():
    sc = pocket_scene()
    root = [[5.0, 15.0, 0.0]]
    first = verify.check(vcases.deployment(root, [14.0]), sc, resolution=1.0, los=False)
    ticks = [np.arange(1.5, 40.0, 4.0), np.arange(1.5, 30.0, 4.0),
             np.append(np.arange(2.5, 20.0 + DZ - 3, 4.0), 18.5 + DZ - 3)]
    pts = np.array([(x, y, z) for x in ticks[0] for y in ticks[1] for z in ticks[2]])
    pts = pts[first.reach.contains(first.grid.cell_of(pts))]
    return tuple(map(tuple, np.vstack([root, pts, AXIS])))


@pytest.fixture(scope="module")
def pocket_verdict():
    """The whole-grid verdict of the pocket scene (2 m body) with :func:`pocket_robots`: one
    check (several seconds), read by the tests below that ask for exactly this verdict (each
    computed the same check itself before; none changes it)."""
    sc = pocket_scene()
    pts = pocket_robots(sc)
    dep = vcases.deployment(pts, np.full(len(pts), 14.0))
    return sc, dep, verify.check(dep, sc, resolution=1.0)


def test_a_pocket_the_robot_cannot_enter_and_nobody_sees_is_unobservable_and_passes(pocket_verdict):
    _, _, v = pocket_verdict
    assert v.passed, v.summary()
    un = v.observability
    # The room (10^3 voxels) and leg 2 (2 x 1 x 2) are shown unobservable; leg 1 is seen.
    assert un["voxels"] == 10 ** 3 + 4 and un["not_shown_voxels"] == 0
    (room,) = v.unobservable.holes
    assert room.bbox_min == (28, 2, 7) and room.bbox_max == (38, 13, 17)
    assert v.checks["reachability"].figures["unreachable_pockets"] == 0
    assert v.checks["los_coverage"].figures["unobservable_volume_m3"] == un["volume_m3"]
    out = v.to_json()
    jsonschema.validate(json.loads(json.dumps(out)), SCHEMA)
    assert out["unobservable"]["where"][0]["volume_m3"] == 10 ** 3 + 4
    assert "unobservable: 1,004.0 m^3 in 1 components" in v.summary()


def test_without_the_body_the_same_room_is_water_to_cover():
    """A 0.5 m body on 1 m voxels resolves no duct: every voxel of the reachable water is a
    robot position, the room is reachable, and nothing is unobservable: it fails."""
    pts = pocket_robots()                        # the same robots: none in the room
    sc = pocket_scene(body_radius=0.5)
    v = verify.check(vcases.deployment(pts, np.full(len(pts), 14.0)), sc, resolution=1.0)
    assert not v.passed and v.observability["volume_m3"] == 0.0
    assert v.observability["candidate_voxels"] == 0


def test_the_search_alone_and_the_box_pairs_show_the_same_room(pocket_verdict):
    """The default check leaves the room's cells to the proof by box pairs (verify.occlusion)
    once the search's ray budget is spent; asked again with a budget the search finishes in,
    the search alone shows the same 1,004 voxels, and so does the proof asked of all of them."""
    from uwcover_verify.geometry import Obstacles
    from uwcover_verify.sight import unobservable_cells

    sc, _, v = pocket_verdict
    assert v.observability["proof_queries"] > 0
    room = v.unobservable.cells
    obstacles = Obstacles.from_scene(sc)
    alone = unobservable_cells(v.reach, room, 14.0, obstacles, budget=10 ** 8)
    assert alone.unobservable.all() and alone.proof_queries == 0 and alone.rays > 10 ** 6
    proved = unobservable_cells(v.reach, room, 14.0, obstacles, budget=0)
    assert proved.unobservable.all() and proved.rays == 0 and proved.proof_queries > 0
    assert proved.not_shown == alone.not_shown == 0 and len(room) == 10 ** 3 + 4


def test_a_memo_over_checks_asks_nothing_twice_and_changes_no_answer(pocket_verdict):
    """The repair's memo (``observed``): cells decided once are not asked again under the
    same reachable positions and range; a check with the memo filled casts no ray and sets
    apart the same 1,004 voxels; another range is another key."""
    from uwcover_verify.geometry import Obstacles
    from uwcover_verify.sight import unobservable_cells

    sc, dep, v = pocket_verdict
    room, obstacles, memo = v.unobservable.cells, Obstacles.from_scene(sc), {}
    first = unobservable_cells(v.reach, room, 14.0, obstacles, memo=memo)
    again = unobservable_cells(v.reach, room, 14.0, obstacles, memo=memo)
    assert first.unobservable.all() and first.rays > 0
    assert again.unobservable.all() and again.rays == again.proof_queries == 0
    other = unobservable_cells(v.reach, room[:10], 13.0, obstacles, memo=memo)
    assert other.rays > 0 and len(memo) == 2
    w = verify.check(dep, sc, resolution=1.0, observed=memo)
    assert w.passed and w.observability["voxels"] == v.observability["voxels"] == 10 ** 3 + 4
    assert w.observability["rays_cast"] == 0 and "proof_queries" not in w.observability
    assert w.observability["candidate_voxels"] == v.observability["candidate_voxels"]


def test_past_the_proof_s_observer_limit_the_room_is_not_shown(monkeypatch, pocket_verdict):
    """More reachable positions in range than the proof's octree may hold: nothing is shown,
    nothing is guessed."""
    from uwcover_verify import sight
    from uwcover_verify.geometry import Obstacles

    sc, _, v = pocket_verdict
    monkeypatch.setattr(sight, "PROOF_OBSERVERS", 10)
    r = sight.unobservable_cells(v.reach, v.unobservable.cells, 14.0, Obstacles.from_scene(sc), budget=0)
    assert not r.unobservable.any() and r.not_shown == 10 ** 3 + 4 and r.proof_queries == 0
    assert v.reach.count_in((0, 0, 0), v.grid.shape) == v.reach.count()
    # A window past the grid's edges: clipped, the cells in C order, as contains() says.
    lo, hi = np.array([3, -2, 4]), np.array([30, 20, 100])
    every = np.argwhere(np.ones(v.grid.shape, dtype=bool))
    box = every[np.all((every >= np.maximum(lo, 0)) & (every < np.minimum(hi, v.grid.shape)), axis=1)]
    assert np.array_equal(v.reach.cells_in(lo, hi), box[v.reach.contains(box)])
    assert v.reach.count_in(lo, hi) == int(v.reach.contains(box).sum()) > 0


def test_the_search_is_exhaustive_or_says_it_is_not(monkeypatch, pocket_verdict):
    """With both budgets too small to try every observer, nothing is shown unobservable: the
    room's voxels count as observable, and the verdict fails."""
    from uwcover_verify import occlusion, sight

    sc, dep, _ = pocket_verdict
    monkeypatch.setattr(sight, "OBSERVE_RAYS", 1000)
    monkeypatch.setattr(occlusion, "PROOF_QUERIES", 10)
    v = verify.check(dep, sc, resolution=1.0)
    assert not v.passed
    assert v.observability["not_shown_voxels"] > 0 and v.observability["voxels"] == 0
    assert "not shown" in v.summary()


def test_observer_offsets_are_every_cell_within_range_nearest_first():
    off = observer_offsets((1.0, 1.0, 1.0), 2.0)
    d = np.linalg.norm(off, axis=1)
    assert np.all(np.diff(d) >= 0) and d.max() <= 2.0 and not np.any(np.all(off == 0, axis=1))
    want = sum(1 for i in range(-2, 3) for j in range(-2, 3) for k in range(-2, 3)
               if 0 < i * i + j * j + k * k <= 4)
    assert len(off) == want == 32


def test_unobservable_water_is_the_same_in_slabs(pocket_verdict):
    sc, dep, one = pocket_verdict    # the whole grid's verdict, checked once for the module
    # Four slabs of ten layers (each slab costs about 2.5 s here, most of it per-slab set-up).
    many = verify.check(dep, sc, resolution=1.0, block_voxels=30 * 22 * 10)
    assert many.blocks == 4
    assert json.dumps(many.to_json()) == json.dumps(one.to_json())
    assert np.array_equal(many.unobservable.cells, one.unobservable.cells)
    assert many.unobservable.holes == one.unobservable.holes


def test_the_recording_draws_unobservable_water(tmp_path, pocket_verdict):
    from tests.rrd import chunks_by_entity, column
    from uwcover_verify.record import write_recording

    sc, _, v = pocket_verdict
    write_recording(tmp_path / "v.rrd", v, sc)
    ent = chunks_by_entity(tmp_path / "v.rrd")
    assert {"verify/unobservable/components", "verify/unobservable/voxels"} <= set(ent)
    centres = np.array(column(ent["verify/unobservable/voxels"], "Boxes3D:centers")).reshape(-1, 3)
    assert len(centres) == v.observability["voxels"] == 1004


def test_the_command_line_takes_the_body_radius(tmp_path):
    """``uwcover verify --body-radius`` overrides the scene's: the robot beyond the 2 m slit
    is reachable without a body and not with a 2 m one."""
    import subprocess
    import sys

    from uwcover import deployment as deployment_io
    from uwcover_verify.cli import main

    (tmp_path / "slit.toml").write_text(
        'name = "slit"\nseed = 1\n[workspace]\nmin = [0.0, 0.0, 0.0]\nmax = [40.0, 20.0, 20.0]\n'
        '[[ships]]\nname = "p1"\nposition = [5.0, 10.0, 0.0]\nrobots = 2\n'
        'manifest = [{ r_dc = 10.0, speed = 1.0 }]\n'
        '[[obstacles]]\ntype = "box"\nmin = [18.0, -1.0, -1.0]\nmax = [22.0, 9.0, 21.0]\n'
        '[[obstacles]]\ntype = "box"\nmin = [18.0, 11.0, -1.0]\nmax = [22.0, 21.0, 21.0]\n')
    dep = vcases.deployment([(5, 10, 0), (30, 10, 10)], [10.0, 10.0])
    deployment_io.write(dep, tmp_path / "d.json")
    codes = {}
    for b in ("0", "2"):
        args = [str(tmp_path / "d.json"), "--scene", str(tmp_path / "slit.toml"), "--no-los", "--body-radius",
                b, "--json", str(tmp_path / f"v{b}.json"), "--quiet", "--force"]
        if b == "2":   # the process's own command line, `python -m uwcover_verify`, once
            out = subprocess.run([sys.executable, "-m", "uwcover_verify", *args], capture_output=True,
                                 text=True, timeout=300)
            assert out.returncode in (0, 1), out.stdout + out.stderr
        else:          # the same main() in this process: an interpreter fewer (a few seconds)
            assert main(args) in (0, 1)
        codes[b] = json.loads((tmp_path / f"v{b}.json").read_text())["checks"]["reachability"]["status"]
    assert codes == {"0": "pass", "2": "fail"}
