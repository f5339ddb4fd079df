"""``volume_greedy``, the placement policy beyond the paper (:mod:`uwcover.sim.policies.volume_greedy`):
fewer robots than Algorithm 1's own rule on the open workspace, still connected and hole-free
to the independent verifier, on the paper's workspace and through the narrow passage."""
from __future__ import annotations

import numpy as np
import pytest

import uwcover_verify as verify
from tests.conftest import ROOT
from uwcover import pipeline
from uwcover.scene import POLICIES, load_scene
from uwcover.sim.engine import run


def _placed(dep) -> int:
    return sum(r.status == "placed" for r in dep.robots)


@pytest.fixture(scope="module")
def open_runs():
    base = load_scene(ROOT / "scenes/paper-open.toml")
    return {(policy, seed): (run(base.with_(seed=seed, policy=policy)), base.with_(seed=seed, policy=policy))
            for policy in ("first", "volume_greedy") for seed in (0, 3)}


def test_it_is_a_policy_next_to_the_papers_four():
    assert POLICIES[:4] == ("first", "random", "nearest_ship", "max_new_volume")
    assert POLICIES[4] == "volume_greedy"


@pytest.mark.parametrize("seed", [0, 3])
def test_paper_open_is_verified_with_fewer_robots_than_the_papers_rule(open_runs, seed):
    dep, scene = open_runs[("volume_greedy", seed)]
    paper_rule, _ = open_runs[("first", seed)]
    assert dep.status == "complete" and dep.frontier_left == 0
    # Measured: 18 and 20 robots (the paper's rule: 29 and 27) on seeds 0 and 3.
    assert _placed(dep) <= _placed(paper_rule) - 6
    assert _placed(dep) <= 21
    v = verify.check(dep, scene, resolution=2.0)
    assert v.passed, v.summary()
    assert v.checks["coverage"].status == "pass" and v.checks["downlink"].status == "pass"


def test_every_target_is_inside_its_hosts_reach_and_some_are_well_inside(open_runs):
    """The rule: a target lies along one of the host's clear rays, at most r_dc - margin from
    the host as the network knows it, and not only on the boundary as in the paper."""
    dep, scene = open_runs[("volume_greedy", 0)]
    by_id = {r.id: r for r in dep.robots}
    inside = 0
    for r in dep.robots:
        if r.host is None or r.status != "placed":
            continue
        host = by_id[r.host]
        d = np.linalg.norm(np.subtract(r.target, host.position))
        assert d <= host.r_dc - scene.policy.margin + 1e-6
        inside += d < 0.9 * (host.r_dc - scene.policy.margin)
    assert inside >= 3


def test_same_seed_same_deployment(open_runs):
    dep, scene = open_runs[("volume_greedy", 3)]
    again = run(scene)
    assert [r.position for r in again.robots] == [r.position for r in dep.robots]


@pytest.mark.parametrize("policy", ["volume_greedy", "blueprint"])
def test_narrow_passage_is_verified_connected_and_hole_free(policy):
    # blueprint's plan knows nothing of the wall; what it cannot reach, its fallback must.
    scene = load_scene(ROOT / "scenes/narrow-passage.toml").with_(seed=0, policy=policy)
    res = pipeline.deploy(scene, resolution=2.0)
    assert res.verdict.passed, res.verdict.summary()
    assert {res.verdict.checks[c].status for c in ("coverage", "los_coverage", "downlink")} == {"pass"}
    far = [r for r in res.deployment.robots if r.status == "placed" and r.position[0] > 105]
    assert far, "no robot reached the far side of the wall"
