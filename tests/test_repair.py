"""The repair loop: the verifier's holes go back to the engine as targets until none is left."""
from __future__ import annotations

import json

import numpy as np

from tests.conftest import ROOT
from uwcover.cli import main


def _coarse_passage(tmp_path):
    """The narrow passage with the ship at (40, 50, 0) and seed 3: no sonar ray finds the
    window, so Algorithm 1 stops with the whole far side a hole."""
    text = (ROOT / "scenes/narrow-passage.toml").read_text()
    text = text.replace("position = [50.0, 50.0, 0.0]", "position = [40.0, 50.0, 0.0]").replace("seed = 1", "seed = 3")
    path = tmp_path / "passage36.toml"
    path.write_text(text)
    return path


def test_without_repair_the_far_side_is_one_big_hole(tmp_path):
    scene = _coarse_passage(tmp_path)
    assert main(["run", str(scene), "--out", str(tmp_path / "a"), "--no-record", "--no-plot",
                 "--resolution", "2"]) == 1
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
    for r in far:  # every crossing of the wall plane is inside the 12 m window
        pts = np.array(r["path"] + [r["position"]])
        for a, b in zip(pts[:-1], pts[1:]):
            if (a[0] - 100) * (b[0] - 100) < 0:
                x = a + (100 - a[0]) / (b[0] - a[0]) * (b - a)
                assert 44 <= x[1] <= 56 and 44 <= x[2] <= 56
