"""Algorithm 1 end to end: the paper's theorems as checks on real runs, with brute force where
the engine's own geometry would be circular."""
from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import jsonschema
import numpy as np
import pytest

from tests.conftest import ROOT, small_scene, through_the_window, window_crossings
from uwcover import deployment as deployment_io
from uwcover.sim.engine import run
from uwcover.events import Arrived, Dropped, GraphsMerged, Replaced, Step, TargetChosen
from uwcover.scene import POLICIES, InputError, load_scene

SCHEMA = json.loads((ROOT / "uwcover/schemas/deployment-1.schema.json").read_text())
NO_USBL_NOISE = {"bearing_sigma_deg": 0.0, "range_sigma": 0.0, "depth_sigma": 0.0}


def _holes_fraction(dep, scene, h=4.0):
    """Brute force: free lattice points (sphere obstacles tested analytically, a margin for the
    inscribed icosphere) inside no robot's sphere, over free lattice points."""
    lo, hi = np.array(scene.workspace.min), np.array(scene.workspace.max)
    g = [np.arange(a + h / 2, b, h) for a, b in zip(lo, hi)]
    p = np.stack(np.meshgrid(*g, indexing="ij"), -1).reshape(-1, 3)
    free = np.ones(len(p), bool)
    for o in scene.obstacles:
        free &= np.linalg.norm(p - o.center, axis=1) > o.radius
    covered = np.zeros(len(p), bool)
    for c, r in zip(dep.positions(), dep.radii()):
        covered |= np.einsum("ij,ij->i", p - c, p - c) < r * r
    return (free & ~covered).sum() / free.sum()


def test_paper_scene_completes_without_holes_bar_finite_q(paper_run, paper_scene):
    dep, _ = paper_run
    assert dep.status == "complete" and dep.frontier_left == 0
    # Theorem 4 holds as Q -> infinity; with Q = 36 * 36 a few slivers stay open (measured
    # 4e-6 of the free volume at 2 m); at a 4 m lattice at most 1e-4.
    assert _holes_fraction(dep, paper_scene) < 1e-4


DROPPED_SEED_1, MISSION_SEED_1 = 29, 1005.0


def test_paper_scene_figures_are_stable(paper_run):
    dep, _ = paper_run
    # Regression figures for seed 1 (README table): a change here must be explained.
    # 0.2: wall probes, links by range and clear line, arrival correction (26 robots, 876 s in 0.1).
    assert sum(s.dropped for s in dep.ships) == DROPPED_SEED_1
    assert dep.mission_time_s == MISSION_SEED_1


def test_same_seed_same_bytes_other_seed_other_bytes(tmp_path, paper_scene, paper_run):
    # The session's run of the scene against a fresh one: no state one run leaves changes the next.
    a, b, c = tmp_path / "a.json", tmp_path / "b.json", tmp_path / "c.json"
    deployment_io.write(paper_run[0], a)
    deployment_io.write(run(paper_scene), b)
    deployment_io.write(run(dataclasses.replace(paper_scene, seed=2)), c)
    assert a.read_bytes() == b.read_bytes()
    assert a.read_bytes() != c.read_bytes()


def test_output_validates_against_the_json_schema_and_round_trips(tmp_path, paper_run):
    dep, _ = paper_run
    path = tmp_path / "d.json"
    deployment_io.write(dep, path)
    data = json.loads(path.read_text())
    jsonschema.validate(data, SCHEMA)
    again = deployment_io.read(path)
    assert again.to_json() == dep.to_json()


def test_paths_are_safe_brute_force(paper_run, paper_scene):
    """Theorem 2: every travelled segment misses every obstacle. Sampled every 0.25 m against
    the analytic spheres (the mesh is inscribed: up to 0.2 % of r inside them)."""
    dep, _ = paper_run
    for r in dep.placed():
        pts = np.array(r.path + [r.position])
        for a, b in zip(pts[:-1], pts[1:]):
            n = max(2, int(np.linalg.norm(b - a) / 0.25))
            seg = a + np.linspace(0, 1, n)[:, None] * (b - a)
            for o in paper_scene.obstacles:
                assert np.linalg.norm(seg - o.center, axis=1).min() > o.radius * (1 - 2e-3)


def test_paths_follow_graph_edges_from_the_first_robot(paper_run):
    """Theorem 1: the path is n_1^s -> ... -> host along directed edges, then the target."""
    dep, events = paper_run
    edges = {(int(s), int(d)) for s, d, _ in dep.edges}
    by_id = {r.id: r for r in dep.robots}
    chosen = {e.robot: e for e in events if isinstance(e, TargetChosen)}
    roots = {r.ship: r.id for r in dep.robots if r.index == 1}
    for rid, ev in chosen.items():
        waypoints = ev.waypoints
        # reconstruct the robot ids of the path from positions
        ids = [next(k for k, o in by_id.items() if o.position is not None and
                    np.allclose(o.position, w)) for w in waypoints[:-1]]
        assert ids[0] == roots[by_id[rid].ship] or by_id[ids[0]].index == 1
        assert all((a, b) in edges for a, b in zip(ids[:-1], ids[1:]))
        assert ids[-1] == ev.host


def test_margin_keeps_every_host_edge_and_margin_zero_breaks_them(paper_scene):
    def broken_host_edges(margin, seed, correct=False):
        sc = paper_scene.with_(seed=seed, margin=margin, **{"policy.correct_arrival": correct})
        dep = run(sc)
        edges = {(int(s), int(d)) for s, d, _ in dep.edges}
        return sum(1 for r in dep.placed() if r.host is not None and (r.host, r.id) not in edges)

    assert all(broken_host_edges(3.0, s) == 0 for s in range(4))
    # With margin 0 the arrival correction (default) keeps the host edges; without it
    # (the paper's literal rule) they break.
    # The paper's literal rule: targets on the boundary, sigma = 1 m noise breaks about half.
    # The seeds after the count reaches 10 cannot undo it: they are not run.
    broken = 0
    for s in range(4):
        broken += broken_host_edges(0.0, s)
        if broken >= 10:
            break
    assert broken >= 10
    assert sum(broken_host_edges(0.0, s, correct=True) for s in range(4)) == 0


def test_localization_is_exact_without_usbl_noise():
    """Theorem 2's chain with perfect USBL gives the true position of every robot."""
    dep = run(small_scene(noise=NO_USBL_NOISE))
    for r in dep.placed():
        np.testing.assert_allclose(r.estimate, r.position, atol=1e-9)


def test_localization_error_grows_with_hops(paper_scene, paper_run):
    errors: dict[int, list[float]] = {}
    assert paper_scene.seed == 1   # the session's run is seed 1's
    for seed in range(3):
        dep = paper_run[0] if seed == paper_scene.seed else run(dataclasses.replace(paper_scene, seed=seed))
        for r in dep.placed():
            errors.setdefault(r.hops, []).append(float(np.linalg.norm(np.subtract(r.estimate, r.position))))
    assert np.mean(errors[0]) == 0.0  # the ship's GPS
    assert np.mean(errors[1]) < np.mean(errors[max(errors)])


def test_steps_obey_eq11_and_count_matches_record(paper_run):
    dep, events = paper_run
    speed = {r.id: r.speed for r in dep.robots}
    last = {e.robot: e.position for e in events if isinstance(e, Dropped)}
    steps = [e for e in events if isinstance(e, Step)]
    assert len(steps) == dep.steps
    for e in steps:
        assert np.linalg.norm(e.position - last[e.robot]) <= speed[e.robot] * 1.0 + 1e-9
        last[e.robot] = e.position
    arrived = {e.robot: e for e in events if isinstance(e, Arrived)}
    for r in dep.placed():
        np.testing.assert_array_equal(arrived[r.id].position, r.position)


def test_neighbour_pings_equal_a_brute_force_recount(paper_run, paper_scene):
    """5 |N(n)| per new robot (Section 2.4), N(n) = earlier robots linked to it either way:
    within r_n or r_m and on a clear segment (assumption A1)."""
    from uwcover.geometry.world import World

    dep, events = paper_run
    world = World(paper_scene)
    order = [e.robot for e in events if isinstance(e, Arrived)]
    by_id = {r.id: r for r in dep.robots}
    total = 0
    for k, rid in enumerate(order):
        n = by_id[rid]
        for other in order[:k]:
            m = by_id[other]
            d = np.linalg.norm(np.subtract(n.position, m.position))
            clear = world.segments_clear(np.array([n.position]), np.array([m.position]))[0]
            total += 5 * bool(clear and d <= max(n.r_dc, m.r_dc))
    assert dep.pings["neighbor"] == total


def test_two_ships_merge_and_never_share_a_claimed_target(paper_run):
    dep, events = paper_run
    assert any(isinstance(e, GraphsMerged) and e.ships == (0, 1) for e in events)
    by_id = {r.id: r for r in dep.robots}
    chosen = [e for e in events if isinstance(e, TargetChosen)]
    for i, a in enumerate(chosen):
        ra = by_id[a.robot]
        for b in chosen[i + 1:]:
            if b.t >= ra.t_arrive:  # a had arrived: no claim left
                continue
            # b chose while a was under way: b's frontierPoint lies outside a's claimed sphere
            rb = by_id[b.robot]
            host = by_id[b.host]
            fp = np.subtract(rb.target, host.position) * host.r_dc / (host.r_dc - dep.margin) + host.position
            assert np.linalg.norm(fp - np.array(ra.target)) >= ra.r_dc - 2.0  # 2 m: localization slack


def test_breaking_robots_sends_replacements_and_closes_holes(paper_scene):
    events = []
    sc = dataclasses.replace(paper_scene, faults=dataclasses.replace(paper_scene.faults, break_count=3))
    dep = run(sc, events.append)
    broken = [r.id for r in dep.robots if r.status == "broken"]
    assert len(broken) == 3
    assert not any(s in broken or d in broken for s, d, _ in dep.edges)
    replaced = {e.broken for e in events if isinstance(e, Replaced)}
    assert replaced and replaced <= set(broken)
    assert dep.status == "complete"
    assert _holes_fraction(dep, paper_scene) < 1e-4


def test_breaking_unplaced_ids_is_a_clear_input_error(paper_scene):
    sc = dataclasses.replace(paper_scene, faults=dataclasses.replace(paper_scene.faults, break_ids=(49,)))
    with pytest.raises(InputError, match="faults.ids"):
        run(sc)
    sc = dataclasses.replace(paper_scene, faults=dataclasses.replace(paper_scene.faults, break_count=99))
    with pytest.raises(InputError, match="faults.break"):
        run(sc)


def test_delays_shift_the_schedule():
    base = run(small_scene())
    slow = run(small_scene(delays={"path_search_s": 7.0, "per_hop_s": 2.0}))
    assert slow.mission_time_s > base.mission_time_s
    second = next(r for r in slow.robots if r.index == 2)
    # first step one dt after the search delay; its trajectory has ceil(L / (U dt)) steps
    length = float(np.linalg.norm(np.diff(np.array(second.path), axis=0), axis=1).sum())
    assert second.t_arrive == second.t_drop + 7.0 + np.ceil(length / second.speed)


def test_time_limit_stops_the_run():
    full = run(small_scene())
    fifth = next(r for r in full.robots if r.index == 5)
    limit = fifth.t_drop + 2.5  # robot 5 is under way then
    dep = run(small_scene(time_limit_s=limit))
    assert dep.status == "time_limit"
    assert dep.mission_time_s <= limit
    moving = [r for r in dep.robots if r.status == "moving"]
    assert [r.index for r in moving] == [5] and moving[0].t_arrive is None
    # it stopped at its last step, 2 dt into its path
    np.testing.assert_allclose(np.linalg.norm(np.subtract(moving[0].position, moving[0].path[0])),
                               2 * moving[0].speed, atol=1e-9)


def test_running_out_of_robots_is_reported():
    dep = run(small_scene(ships=[{"position": [40, 40, 0], "robots": 2}]))
    assert dep.status == "out_of_robots" and dep.frontier_left > 0
    assert [r.status for r in dep.robots] == ["placed", "placed"]


# The blueprint policy's run is almost all its plan: on the 160 m cube a 9-robot fit of about
# 10 s, on a 130 m cube a 6-robot fit (measured: 6 robots placed, all 6 sites) in under a
# second. The engine follows a plan, confirms each site and stops at no frontierPoint left
# the same way on either: the smaller cube proves the same cover. The two greedy policies
# score every candidate by the volume it adds, shadow_greedy casting rays for it: on the
# 130 m cube 9 robots each, not 12, in under half the time (measured: complete and no hole
# at 2 m on both cubes; shadow_greedy 3.2 s there, 7.4 s on the 160 m cube).
SMALLER_CUBE = {"min": [0, 0, 0], "max": [130, 130, 130]}
WORKSPACE = {"blueprint": SMALLER_CUBE, "shadow_greedy": SMALLER_CUBE, "volume_greedy": SMALLER_CUBE}


@pytest.mark.parametrize("policy", POLICIES)
def test_every_policy_covers_the_open_workspace(policy):
    sc = small_scene(policy={"frontier": policy},
                     **({"workspace": WORKSPACE[policy]} if policy in WORKSPACE else {}))
    dep = run(sc)
    assert dep.status == "complete"
    # Finite Q leaves slivers the boundary points step over (at 10 degrees, 17 m apart on a
    # 100 m sphere); measured up to 0.1 % of a 100 m cube at 2 m.
    assert _holes_fraction(dep, sc, h=2.0) < 5e-3


def test_narrow_passage_threads_the_window():
    sc = load_scene(ROOT / "scenes/narrow-passage.toml")
    dep = run(sc)
    far = [r for r in dep.placed() if r.position[0] > 105]
    assert far, "no robot reached the far side of the wall"
    for r in far:
        assert window_crossings(r.path) and through_the_window(r.path + [r.position])
    assert _holes_fraction(dep, dataclasses.replace(sc, obstacles=()), h=4.0) < 0.02


def test_every_waypoint_stays_in_the_workspace(paper_scene, paper_run):
    """Frontier points pass the box test in localized coordinates; the true targets must still
    be inside (robot 6 of seed 1 once aimed 0.6 m outside x = 0)."""
    lo, hi = np.array(paper_scene.workspace.min), np.array(paper_scene.workspace.max)
    assert paper_scene.seed == 1   # seed 1's run is the session's
    for seed in range(1, 6):
        dep = paper_run[0] if seed == 1 else run(dataclasses.replace(paper_scene, seed=seed))
        for r in dep.placed():
            pts = np.array(r.path + [r.position])
            assert np.all((pts >= lo) & (pts <= hi)), (seed, r.id)


def test_a_ship_woken_twice_at_one_instant_still_moves_one_robot():
    from uwcover.sim.engine import Engine
    from uwcover.sim.schedule import READY

    engine = Engine(small_scene())
    engine.schedule.push(0.0, READY, 0)  # as when two other ships' robots arrive at the same second
    dep = engine.run()
    legs = sorted((r.t_drop, r.t_arrive) for r in dep.robots if r.host is not None)
    assert all(b0 >= a1 for (_, a1), (b0, _) in zip(legs, legs[1:]))


def test_one_moving_robot_per_ship_with_three_ships():
    """Three ships wake each other at the same instants; each still moves one robot at a time,
    and no two robots ever head for the same target."""
    ships = [{"position": p, "robots": 20} for p in ([20, 20, 0], [140, 20, 0], [80, 140, 0])]
    for seed in range(6):
        dep = run(small_scene(seed=seed, ships=ships))
        assert dep.status == "complete"
        for s in range(3):
            legs = sorted((r.t_drop, r.t_arrive) for r in dep.robots
                          if r.ship == s and r.host is not None and r.t_arrive is not None)
            assert all(b0 >= a1 for (_, a1), (b0, _) in zip(legs, legs[1:]))
        targets = [tuple(r.target) for r in dep.robots if r.host is not None]
        assert len(set(targets)) == len(targets)


@pytest.mark.parametrize("breaks", [1, 3, 5])
def test_relinking_restores_downlink_after_failures(paper_scene, breaks):
    """paper --break K, seeds 0-3: every placed robot is reached from a first robot again
    (Theorem 3); without re-linking some robots are cut off (their in-links came from broken
    robots).

    The verifier's downlink check is on its link graph (uwcover_verify.links.find_links: the
    robots' positions and ranges, each segment's exact line of sight through the obstacles),
    not on its voxels: at 8 m it gives the 4 m status and figures on all 24 runs of this
    test (breaks 1, 3, 5, seeds 0-3, with and without re-linking; measured), in a fifth of
    the 4 m check's time (the grid checks, which this test does not read)."""
    import uwcover_verify as verify

    def downlink(seed, relink):
        sc = paper_scene.with_(seed=seed, breaks=breaks, **{"faults.relink": relink})
        return verify.check(run(sc), sc, resolution=8.0, los=False).checks["downlink"].status

    assert [downlink(s, True) for s in range(4)] == ["pass"] * 4
    if breaks > 1:  # some seed is cut off: the seeds after the first that is are not run
        assert any(downlink(s, False) == "fail" for s in range(4))
