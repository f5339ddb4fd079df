"""``Obstacles.contains`` finds each obstacle's points in the points sorted by x: it must give
every obstacle's own answer (``inside_each``) on the same points."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import trimesh

from uwcover.scene import load_scene
from uwcover_verify.geometry import Obstacles

SCENES = Path(__file__).resolve().parents[2] / "scenes"


def _each(obstacles: Obstacles, points: np.ndarray) -> np.ndarray:
    out = np.zeros(len(points), dtype=bool)
    for k in range(len(obstacles)):
        out |= obstacles.inside_each(k, points)
    return out


def test_two_boxes_one_point_in_each_and_one_in_neither():
    a = trimesh.creation.box(extents=(2, 2, 2))
    b = trimesh.creation.box(extents=(2, 2, 2))
    b.apply_translation((10, 0, 0))
    obstacles = Obstacles([a, b], origin=np.array([-5.0, -5.0, -5.0]))
    points = np.array([[10.2, 0.3, -0.4], [5.0, 0.0, 0.0], [-0.5, 0.5, 0.5], [np.nan, 0.0, 0.0]])
    assert obstacles.contains(points).tolist() == [True, False, True, False]


def test_the_kelp_forest_answers_obstacle_by_obstacle():
    obstacles = Obstacles.from_scene(load_scene(SCENES / "kelp.toml"))
    assert len(obstacles) > 50
    rng = np.random.default_rng(7)
    lo, hi = obstacles.boxes[:, 0].min(axis=0), obstacles.boxes[:, 1].max(axis=0)
    points = rng.uniform(lo, hi, size=(20_000, 3))
    # Points on the boxes' faces and corners too: the windows hold both ends.
    corners = np.concatenate([obstacles.boxes[:, 0], obstacles.boxes[:, 1]])
    points = np.vstack([points, corners, corners + [0.0, 1e-9, 0.0]])
    got = obstacles.contains(points)
    want = _each(obstacles, points)
    assert got.any() and (~got).any()
    assert np.array_equal(got, want)


def test_in_boxes_grown_by_a_pad_holds_what_each_grown_box_holds():
    obstacles = Obstacles.from_scene(load_scene(SCENES / "kelp.toml"))
    rng = np.random.default_rng(3)
    lo, hi = obstacles.boxes[:, 0].min(axis=0) - 5.0, obstacles.boxes[:, 1].max(axis=0) + 5.0
    points = rng.uniform(lo, hi, size=(5_000, 3))
    got = dict(obstacles.in_boxes(points, pad=2.5))
    for k, (blo, bhi) in enumerate(obstacles.boxes):
        want = np.flatnonzero(np.all((points >= blo - 2.5) & (points <= bhi + 2.5), axis=1))
        assert np.array_equal(got.get(k, np.zeros(0, dtype=np.int64)), want), k
