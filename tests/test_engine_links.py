"""uwcover/sim/engine.py: links, arrival correction, failures during the deployment, wall probes.

The engine and the verifier decide links each in their own code, by one rule (range and a clear
segment, assumption A1); here their edge sets are compared on random terrain.
"""
from __future__ import annotations

import numpy as np
import pytest

import uwcover_verify as verify
from tests.conftest import ROOT
from uwcover.algorithm.directions import wall_directions
from uwcover.pipeline import load
from uwcover.scene import parse_scene
from uwcover.sim.engine import run


def _terrain_scene(tmp_path, seed: int):
    """A 160 m x 160 m x 90 m box over a random bumpy seabed (a heightfield) with a rock."""
    rng = np.random.default_rng(seed)
    x = np.linspace(0, 1, 17)
    bumps = sum(rng.uniform(4, 12) * np.sin(2 * np.pi * (rng.uniform(0.5, 2) * x[:, None] + rng.uniform())
                                             ) * np.cos(2 * np.pi * rng.uniform(0.5, 2) * x[None, :])
                for _ in range(3))
    np.save(tmp_path / f"bed{seed}.npy", 70.0 + bumps)
    data = {"name": f"terrain{seed}", "seed": seed,
            "workspace": {"min": [0, 0, 0], "max": [160, 160, 90]},
            "ships": [{"position": [30, 30, 0], "robots": 30}],
            "obstacles": [{"type": "heightfield", "file": f"bed{seed}.npy", "cell": [10.0, 10.0]},
                          {"type": "sphere", "center": list(rng.uniform([50, 50, 30], [110, 110, 50])),
                           "radius": float(rng.uniform(8, 16))}]}
    return parse_scene(data, path=tmp_path / f"terrain{seed}.toml")


@pytest.mark.parametrize("seed", range(6))
def test_engine_and_verifier_agree_on_every_link_over_terrain(tmp_path, seed):
    scene = _terrain_scene(tmp_path, seed)
    dep = run(scene)
    v = verify.check(dep, scene, resolution=4.0, los=False)
    ids = v.robot_ids
    verifier = {(int(ids[a]), int(ids[b])) for a, b in v.links.edges}
    engine = {(int(s), int(d)) for s, d, _ in dep.edges}
    assert len(engine) > 10 and engine == verifier
    assert v.checks["downlink"].status == "pass"


def test_noise_free_margin_zero_does_not_stall():
    """No placement noise and margin 0: targets land on the host's boundary, r + 1e-14 m
    away by rounding; the arrival correction brings each inside, so every host keeps its edge
    (0.1 stalled at 14 robots with rotation 72)."""
    base = load(ROOT / "scenes" / "paper-open.toml")
    scene = base.with_(margin=0.0, steps=72, **{"noise.placement_sigma": 0.0})
    dep = run(scene)
    edges = {(int(s), int(d)) for s, d, _ in dep.edges}
    assert dep.status == "complete"
    assert all((r.host, r.id) in edges for r in dep.placed() if r.host is not None)


def test_failures_during_the_deployment_are_replaced_and_relinked():
    base = load(ROOT / "scenes" / "paper.toml")
    scene = base.with_(seed=0, breaks=3, **{"faults.at_s": 300.0})
    dep = run(scene)
    broken = [r for r in dep.robots if r.status == "broken"]
    assert len(broken) == 3 and all(r.t_arrive <= 300.0 for r in broken)
    assert any(r.t_arrive > 300.0 for r in dep.placed())  # the deployment went on after them
    v = verify.check(dep, scene, resolution=4.0, los=False)
    assert v.checks["downlink"].status == "pass" and v.checks["coverage"].status == "pass"


def test_wall_probes_lie_on_the_walls_of_the_box_and_on_the_sphere():
    """A sphere of 50 m at (30, 30, 0) cuts the faces x = 0, y = 0 and z = 0 of [0, 200]^3;
    every probe point is on the sphere, on a face, inside the box, and both edges it cuts
    (x = y = 0 at z = 40; the x = 0, z = 0 edge at y = 30 +- 40) are among them."""
    c = np.array([30.0, 30, 0])
    d = wall_directions(c, 50.0, np.zeros(3), np.full(3, 200.0), 10.0)
    p = c + 50.0 * d
    np.testing.assert_allclose(np.linalg.norm(p - c, axis=1), 50.0, atol=1e-9)
    assert np.all(np.isclose(p, 0.0, atol=1e-9).any(axis=1))
    assert p.min() > -1e-9 and p.max() < 200.0
    for corner in ([0, 0, np.sqrt(50**2 - 2 * 30**2)], [0, 70, 0], [70, 0, 0]):
        assert np.min(np.linalg.norm(p - corner, axis=1)) < 1e-6
    assert wall_directions(np.array([100.0, 100, 100]), 50.0, np.zeros(3), np.full(3, 200.0), 10.0).shape == (0, 3)


def test_a_site_at_utm_coordinates_runs_and_verifies_as_at_the_origin():
    """The paper scene shifted to (569,900, 7,034,900, 0), a UTM frame: the engine places the
    same robots (shifted, to float64 rounding) and the verifier gives the same verdict, because
    both subtract a float64 origin before Open3D's float32."""
    import copy

    base = load(ROOT / "scenes" / "paper.toml")
    shift = np.array([569_900.0, 7_034_900.0, 0.0])
    doc = copy.deepcopy(base.source)
    doc["workspace"] = {k: list(np.add(v, shift)) for k, v in doc["workspace"].items()}
    for ship in doc["ships"]:
        ship["position"] = list(np.add(ship["position"], shift))
    for o in doc["obstacles"]:
        o["center"] = list(np.add(o["center"], shift))
    moved = parse_scene(doc, path=base.path)
    a, b = run(base), run(moved)
    assert [r.status for r in a.robots] == [r.status for r in b.robots]
    np.testing.assert_allclose(b.positions() - shift, a.positions(), atol=1e-6)
    va = verify.check(a, base, resolution=2.0)
    vb = verify.check(b, moved, resolution=2.0)
    for name in ("coverage", "los_coverage"):
        fa, fb = va.checks[name].figures, vb.checks[name].figures
        assert (fa["hole_components"], fa["hole_volume_m3"]) == (fb["hole_components"], fb["hole_volume_m3"])
    assert va.passed == vb.passed
