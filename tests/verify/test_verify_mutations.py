"""Mutation tests: spoil a good deployment one way at a time; the verifier must catch each, at
the right robot or place.

Two good deployments: the hand-made lattice (every check passes), and the engine's run of the
paper scene (judged against its own unspoilt verdict, since finite Q leaves it small holes).
"""
from __future__ import annotations

import copy
from pathlib import Path

import numpy as np
import pytest

import uwcover_verify as verify
import vcases
from uwcover.sim.engine import run
from uwcover.scene import load_scene

PAPER = Path(__file__).resolve().parents[2] / "scenes" / "paper.toml"
H_PAPER = 4.0    # [m] 125 000 voxels: coarse, fast, and the spoils are tens of metres


@pytest.fixture(scope="module")
def paper():
    scene = load_scene(PAPER)
    return scene, run(scene)


@pytest.fixture(scope="module")
def lattice():
    return vcases.lattice_case()


def unique_voxels(verdict, dep, scene) -> dict[int, np.ndarray]:
    """For each placed robot, the free voxel centres only its sphere holds: brute force on the
    verdict's grid, independent of the voxel kernel."""
    from uwcover.geometry.world import solids_contain

    p = verdict.grid.all_centres()
    free = ~solids_contain(scene, p) if scene.obstacles else np.ones(len(p), dtype=bool)
    placed = dep.placed()
    inside = np.array([np.sum((p - r.position) ** 2, axis=1) <= r.r_dc ** 2 for r in placed])
    count = inside.sum(axis=0)
    return {r.id: p[inside[k] & (count == 1) & free] for k, r in enumerate(placed)}


def most_unique(verdict, dep, scene, *, skip_roots=True) -> tuple[int, np.ndarray]:
    uniq = unique_voxels(verdict, dep, scene)
    roots = {r.id for r in dep.robots if r.index == 1} if skip_roots else set()
    rid = max((k for k in uniq if k not in roots), key=lambda k: (len(uniq[k]), -k))
    return rid, uniq[rid]


def robot(dep, rid):
    return next(r for r in dep.robots if r.id == rid)


def without(dep, rid):
    out = copy.deepcopy(dep)
    out.robots = [r for r in out.robots if r.id != rid]
    return out


# ------------------------------------------------------------------------------- the lattice


def test_lattice_passes_everything(lattice):
    sc, dep = lattice
    v = verify.check(dep, sc, resolution=2.0)
    assert v.passed, v.summary()
    assert all(c.status == "pass" for c in v.checks.values())


def test_lattice_has_no_unique_volume_so_removal_leaves_no_hole(lattice):
    # With r_dc (16 m) above the lattice spacing (15 m), which the links need, every voxel
    # lies in two spheres: removing any one robot must leave coverage intact.
    sc, dep = lattice
    base = verify.check(dep, sc, resolution=2.0, los=False)
    rid, uniq = most_unique(base, dep, sc)
    assert len(uniq) == 0
    v = verify.check(without(dep, rid), sc, resolution=2.0, los=False)
    assert v.checks["coverage"].status == "pass"


def test_lattice_shifted_robot_is_caught_by_its_estimate(lattice):
    sc, dep = lattice
    bad = copy.deepcopy(dep)
    r = bad.robots[31]
    old = np.array(r.position)
    step = 30.0 * np.sign(30.0 - old + 0.1) * np.array([1.0, 1.0, 0.0]) / np.sqrt(2)
    r.position = (old + step).tolist()
    r.path.append(old.tolist())       # it went where it should, then drifted off
    v = verify.check(bad, sc, resolution=2.0, los=False)
    assert "localization" in v.failed_checks
    (w,) = v.checks["localization"].where
    e0 = np.linalg.norm(np.subtract(robot(dep, r.id).estimate, old))
    assert w["robot"] == r.id and 30 - e0 <= w["error_m"] <= 30 + e0


def test_lattice_path_through_the_rock_is_caught_at_its_segment(lattice):
    sc, dep = lattice
    bad = copy.deepcopy(dep)
    r = bad.robots[10]
    r.path = r.path[:1] + [[22.5, 22.5, 22.5]] + r.path[1:]
    v = verify.check(bad, sc, resolution=3.0, los=False)
    assert v.failed_checks == ["safe_paths"]
    got = [(w["robot"], w["segment"], w["problem"]) for w in v.checks["safe_paths"].where]
    assert got == [(r.id, 0, "crosses an obstacle"), (r.id, 1, "crosses an obstacle")]


def test_lattice_corrupt_estimate_is_caught_at_its_robot(lattice):
    sc, dep = lattice
    bad = copy.deepcopy(dep)
    r = bad.robots[42]
    r.estimate = (np.array(r.estimate) + [0, 20.0, 0]).tolist()
    v = verify.check(bad, sc, resolution=3.0, los=False)
    assert v.failed_checks == ["localization"]
    (w,) = v.checks["localization"].where
    assert w["robot"] == r.id and w["error_m"] == pytest.approx(20.0, abs=0.6)


# --------------------------------------------------------------------------- the paper's run


def test_paper_removed_robot_opens_a_hole_near_it(paper):
    scene, dep = paper
    base = verify.check(dep, scene, resolution=H_PAPER, los=False)
    rid, uniq = most_unique(base, dep, scene)
    v = verify.check(without(dep, rid), scene, resolution=H_PAPER, los=False)
    grown = v.checks["coverage"].figures["hole_volume_m3"] - base.checks["coverage"].figures["hole_volume_m3"]
    assert grown == pytest.approx(len(uniq) * v.grid.voxel_volume, abs=1e-6)
    assert grown > 1000.0
    r = robot(dep, rid)
    big = v.holes.holes[0]
    assert big.reachable and np.linalg.norm(np.subtract(big.centroid, r.position)) < r.r_dc
    assert v.checks["coverage"].status == "fail"


def test_paper_shifted_robot_is_caught(paper):
    scene, dep = paper
    base = verify.check(dep, scene, resolution=H_PAPER, los=False)
    rid, _ = most_unique(base, dep, scene)
    bad = copy.deepcopy(dep)
    r = robot(bad, rid)
    old = np.array(r.position)
    toward = np.array([100.0, 100, 100]) - old
    r.position = (old + 50 * toward / np.linalg.norm(toward)).tolist()
    v = verify.check(bad, scene, resolution=H_PAPER, los=False)
    loc = v.checks["localization"]
    assert loc.status == "fail" and loc.figures["worst_robot"] == rid
    assert [w["robot"] for w in loc.where] == [rid]

    def near_old(verdict) -> float:
        return sum(h.volume_m3 for h in verdict.holes.holes
                   if np.linalg.norm(np.subtract(h.centroid, old)) < r.r_dc)

    assert v.checks["coverage"].status == "fail"
    assert near_old(v) > near_old(base) + 1000.0


def test_paper_path_through_an_obstacle_is_caught(paper):
    scene, dep = paper
    base = verify.check(dep, scene, resolution=H_PAPER, los=False)
    before = {(w["robot"], w["segment"]) for w in base.checks["safe_paths"].where}
    bad = copy.deepcopy(dep)
    r = next(r for r in bad.placed() if len(r.path) >= 2 and r.index != 1 and
             all(w["robot"] != r.id for w in base.checks["safe_paths"].where))
    centre = list(scene.obstacles[0].center)
    r.path = r.path[:1] + [centre] + r.path[1:]
    v = verify.check(bad, scene, resolution=H_PAPER, los=False)
    after = {(w["robot"], w["segment"]) for w in v.checks["safe_paths"].where}
    assert after - before == {(r.id, 0), (r.id, 1)}
    assert v.checks["safe_paths"].status == "fail"


def test_paper_corrupt_estimate_is_caught(paper):
    scene, dep = paper
    bad = copy.deepcopy(dep)
    r = bad.placed()[7]
    e0 = np.linalg.norm(np.subtract(r.estimate, r.position))
    r.estimate = (np.array(r.estimate) + [0, 0, 20.0]).tolist()
    v = verify.check(bad, scene, resolution=H_PAPER, los=False)
    loc = v.checks["localization"]
    assert loc.status == "fail" and [w["robot"] for w in loc.where] == [r.id]
    assert 20 - e0 <= loc.where[0]["error_m"] <= 20 + e0
    base = verify.check(dep, scene, resolution=H_PAPER, los=False)
    assert base.checks["localization"].status == "pass"
