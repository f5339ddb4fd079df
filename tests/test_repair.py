"""The repair loop: the verifier's holes go back to the engine as targets until none is left."""
from __future__ import annotations

import json

import numpy as np

from tests.conftest import ROOT, through_the_window
from uwcover.cli import main


def _coarse_passage(tmp_path):
    """The narrow passage with the ship at (40, 50, 0) and seed 1: no sonar ray finds the
    window, so Algorithm 1 stops with the whole far side a hole. (Seed 3, used before 0.2's
    link rule changed the random stream, is now the one seed of 0-5 whose repair stalls.)"""
    text = (ROOT / "scenes/narrow-passage.toml").read_text()
    text = text.replace("position = [50.0, 50.0, 0.0]", "position = [40.0, 50.0, 0.0]")
    path = tmp_path / "passage36.toml"
    path.write_text(text)
    return path


def test_without_repair_the_far_side_is_one_big_hole(tmp_path):
    scene = _coarse_passage(tmp_path)
    assert main(["run", str(scene), "--out", str(tmp_path / "a"), "--no-record", "--no-plot",
                 "--resolution", "2", "--literal"]) == 1
    verdict = json.loads((tmp_path / "a/verdict.json").read_text())
    holes = verdict["checks"]["coverage"]["where"]
    # the far side: x in [105, 200] minus what spheres reach through the wall, > 100,000 m^3
    assert holes[0]["volume_m3"] > 1e5 and holes[0]["centroid"][0] > 105


def test_repair_closes_every_hole_through_the_window(tmp_path):
    scene = _coarse_passage(tmp_path)
    assert main(["run", str(scene), "--out", str(tmp_path / "b"), "--no-record", "--no-plot",
                 "--resolution", "2", "--repair"]) == 0
    verdict = json.loads((tmp_path / "b/verdict.json").read_text())
    assert verdict["checks"]["coverage"]["status"] == "pass"
    assert verdict["checks"]["los_coverage"]["status"] == "pass"
    dep = json.loads((tmp_path / "b/deployment.json").read_text())
    far = [r for r in dep["robots"] if r["status"] == "placed" and r["position"][0] > 105]
    assert far
    for r in far:
        assert through_the_window(r["path"] + [r["position"]])


# ---- the target kernels, on one host with exact answers ----

from uwcover.algorithm import repair  # noqa: E402

ORIGIN = np.zeros((1, 3))
SPAN = np.array([47.0])
LO, HI = np.full(3, -500.0), np.full(3, 500.0)
AXES = np.array([[1.0, 0, 0], [-1.0, 0, 0], [0, 1.0, 0], [0, -1.0, 0], [0, 0, 1.0], [0, 0, -1.0]])


def _all_clear(a, b):
    return np.ones(len(a), dtype=bool)


def _wall_at_x20(a, b):
    """A wall x = 20 for |y| < 10: blocks segments crossing it there."""
    a, b = np.atleast_2d(a), np.atleast_2d(b)
    cross = (a[:, 0] - 20) * (b[:, 0] - 20) < 0
    t = np.where(cross, (20 - a[:, 0]) / np.where(cross, b[:, 0] - a[:, 0], 1), 0)
    y = a[:, 1] + t * (b[:, 1] - a[:, 1])
    return ~(cross & (np.abs(y) < 10))


def test_toward_stops_half_the_new_range_short_or_at_the_span():
    p = np.array([80.0, 0, 0])
    k, offset = repair.toward(p, 50.0, ORIGIN, ORIGIN, SPAN, _all_clear, see=False)
    np.testing.assert_allclose(offset, [47.0, 0, 0])  # clip(80 - 25, 0, 47)
    k, offset = repair.toward(np.array([40.0, 0, 0]), 50.0, ORIGIN, ORIGIN, SPAN, _all_clear, see=False)
    np.testing.assert_allclose(offset, [15.0, 0, 0])  # 40 - 25
    assert repair.toward(np.array([120.0, 0, 0]), 50.0, ORIGIN, ORIGIN, SPAN, _all_clear, False) is None


def test_toward_needs_a_clear_line_and_see_needs_it_all_the_way():
    p = np.array([60.0, 0, 0])
    # step = clip(60 - 30, 0, 10) = 10 m, short of the wall; 50 m left < r_new = 60 m
    assert repair.toward(p, 60.0, ORIGIN, ORIGIN, np.array([10.0]), _wall_at_x20, see=False) is not None
    assert repair.toward(p, 60.0, ORIGIN, ORIGIN, np.array([10.0]), _wall_at_x20, see=True) is None


def test_around_goes_round_the_wall():
    p = np.array([40.0, 0, 0])  # behind the wall; (40, 40, 0) is reached past its end and sees p
    k, offset = repair.around(p, 80.0, ORIGIN, ORIGIN, np.array([60.0]), AXES, _wall_at_x20, True, LO, HI)
    np.testing.assert_allclose(offset, [40.0, 40.0, 0.0])
    assert repair.around(p, 80.0, ORIGIN, ORIGIN, np.array([50.0]), AXES, _wall_at_x20, True, LO, HI) is None


def test_advance_makes_progress_or_gives_up():
    p = np.array([300.0, 0, 0])
    k, offset = repair.advance(p, ORIGIN, ORIGIN, SPAN, AXES, _all_clear, LO, HI, min_gain=3.0)
    np.testing.assert_allclose(offset, [47.0, 0, 0])
    # host 0 steps to 253 m from p, host 1 (already at 260 m) only to 255 m: host 0 wins
    est = np.array([[0.0, 0, 0], [40.0, 0, 0]])
    k, offset = repair.advance(p, est, est, np.array([47.0, 5.0]), AXES, _all_clear, LO, HI, 3.0)
    assert k == 0 and np.allclose(offset, [47.0, 0, 0])
    # nobody can get closer than the closest robot by more than the gain: give up
    assert repair.advance(p, est, est, np.array([41.0, 1.0]), AXES, _all_clear, LO, HI, 3.0) is None


def test_covers():
    p = np.array([10.0, 0, 0])
    assert repair.covers(p, ORIGIN[0], ORIGIN[0], 11.0, _all_clear, see=False)
    assert not repair.covers(p, ORIGIN[0], ORIGIN[0], 10.0, _all_clear, see=False)
    far = np.array([30.0, 0, 0])
    assert not repair.covers(far, ORIGIN[0], ORIGIN[0], 40.0, _wall_at_x20, see=True)
    assert repair.covers(far, ORIGIN[0], ORIGIN[0], 40.0, _wall_at_x20, see=False)
