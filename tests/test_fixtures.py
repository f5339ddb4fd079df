"""The engine still makes the decisions of the stored reference runs (tests/fixtures/).

A speed-up or a port must not change what the engine does. Each case's deployment record and
event stream (``tests/fixtures/make_fixtures.py`` describes the files) are compared with a
fresh run structurally (``tests/fixtures/compare.py``): same keys, list lengths and types;
ids, statuses, hosts, hops, edges, event kinds, counts and order exactly; floats within 1e-6 m
(positions, estimates, targets, paths, weights and other lengths) or 1e-9 relative (times
[s]). A different CPU or BLAS kernel changes only the last bits, so it passes; a different
decision fails, naming the first robot field or event that differs. Bits are compared only
between two runs in one process (determinism), never against the stored files.

After a deliberate change to the algorithm, regenerate the files with
``.venv/bin/python tests/fixtures/make_fixtures.py`` and commit them with the change.

The comparator's own tests below mutate a stored fixture in one place and check that exactly
that place is reported (or, within the tolerance, nothing).
"""
from __future__ import annotations

import copy
import json
import math
from typing import Any, Callable

import pytest

from tests.fixtures.compare import (LENGTH_ABS_M, deployment_difference, events_difference,
                                    first_difference)
from tests.fixtures.make_fixtures import CASES, HERE, event_rows, frontier_history, run_case, scene_of

# A cheap case without the blueprint's planner (about 0.1 s a run).
CHEAP_CASE = next(c for c in CASES if c[0] == "paper-open-seed3")
# Broken robots, replacements and re-opened frontiers: every kind of row but Planned.
MUTATED_CASE = "paper-break4-seed1"


@pytest.mark.parametrize("name, path, seed, overrides", CASES, ids=[c[0] for c in CASES])
def test_engine_reproduces_stored_deployment(name, path, seed, overrides):
    dep_text, ev_text = run_case(path, seed, overrides)
    problems = [p for p in (deployment_difference(_stored(name, ".json"), json.loads(dep_text)),
                            events_difference(_stored(name, ".events.json"), json.loads(ev_text)))
                if p is not None]
    assert not problems, "\n".join(f"{name}: {p}  [stored != engine]" for p in problems)


def test_engine_indexes_agree_with_robot_state_after_breaks():
    from tests.fixtures.make_fixtures import scene_of
    from uwcover.sim.engine import Engine

    eng = Engine(scene_of("scenes/paper.toml", 1, {"breaks": 4}))
    eng.run()
    placed = [r.id for r in eng.robots if r.status == "placed"]
    assert eng._placed_ids() == placed
    assert eng.graph.marked == {i for i in placed if eng.robots[i].frontier.any()}
    for ship in eng.ships:
        if ship.root is not None:
            reach = {n for n, _, _ in eng.graph.search(ship.root)}
            assert eng.graph.marked_reachable(ship.root) == reach & eng.graph.marked


def test_engine_is_deterministic_within_a_process():
    # The tolerances above hide last-bit differences; on one machine there must be none.
    _, path, seed, overrides = CHEAP_CASE
    first, second = run_case(path, seed, overrides), run_case(path, seed, overrides)
    assert first[0] == second[0], "deployment text differs between two runs in one process"
    assert first[1] == second[1], "events text differs between two runs in one process"


def test_frontier_rows_rebuild_every_frontier():
    # The delta rows lose nothing: re-opened frontiers and closed points rebuild exactly.
    from uwcover.sim.engine import run

    events: list = []
    run(scene_of("scenes/paper-open.toml", 2, {"breaks": 6}), events.append)
    frontiers = [(e.t, e.robot, e.points.tolist()) for e in events if type(e).__name__ == "FrontierChanged"]
    rows = event_rows(events)
    assert frontier_history(rows) == frontiers
    assert sum(r[0] == "FrontierChanged" and r[3] is None for r in rows) > len(frontiers) / 2


# ---- the comparator on a stored fixture, changed in one place ----------------------------------


def _stored(name: str, suffix: str) -> dict:
    return json.loads((HERE / f"{name}{suffix}").read_text())


def _mutated(doc: dict, change: Callable[[dict], Any]) -> dict:
    out = copy.deepcopy(doc)
    change(out)
    return out


@pytest.fixture(scope="module")
def dep() -> dict:
    return _stored(MUTATED_CASE, ".json")


@pytest.fixture(scope="module")
def evs() -> dict:
    return _stored(MUTATED_CASE, ".events.json")


def _robot(dep: dict, where: Callable[[dict], bool]) -> int:
    """The index of a robot past the roots (whose id is not its index by accident of both
    being 0) that ``where`` accepts."""
    return next(k for k, r in enumerate(dep["robots"]) if k > 2 and where(r))


def _row(evs: dict, kind: str, after: int = 10) -> int:
    return next(i for i, r in enumerate(evs["events"]) if i > after and r[0] == kind)


def test_comparator_accepts_the_stored_fixture_itself(dep, evs):
    assert deployment_difference(dep, copy.deepcopy(dep)) is None
    assert events_difference(evs, copy.deepcopy(evs)) is None


def test_comparator_ignores_last_bit_noise_in_every_float(dep, evs):
    # What another CPU does: every float a few ulps off (relative, so 0.0 stays 0.0).
    assert deployment_difference(dep, _nudged(dep)) is None
    assert events_difference(evs, _nudged(evs)) is None


def _nudged(tree: Any) -> Any:
    if isinstance(tree, float):
        return tree * (1 + 4 * 2.0**-52)
    if isinstance(tree, list):
        return [_nudged(v) for v in tree]
    if isinstance(tree, dict):
        return {k: _nudged(v) for k, v in tree.items()}
    return tree


def test_comparator_names_a_changed_host(dep):
    k = _robot(dep, lambda r: r["host"] is not None)
    robot = dep["robots"][k]
    changed = _mutated(dep, lambda d: d["robots"][k].update(host=robot["host"] + 1))
    assert deployment_difference(dep, changed) == \
        f"robots[{k}] (id {robot['id']}).host: {robot['host']} != {robot['host'] + 1}"


def test_comparator_names_a_changed_status(dep):
    k = _robot(dep, lambda r: r["status"] == "placed")
    changed = _mutated(dep, lambda d: d["robots"][k].update(status="broken"))
    assert deployment_difference(dep, changed) == \
        f'robots[{k}] (id {dep["robots"][k]["id"]}).status: "placed" != "broken"'


@pytest.mark.parametrize("where", ["middle", "last"])
def test_comparator_names_a_dropped_edge(dep, where):
    n = len(dep["edges"])
    j = n // 2 if where == "middle" else n - 1
    changed = _mutated(dep, lambda d: d["edges"].pop(j))
    problem = deployment_difference(dep, changed)
    if where == "middle":
        # The edges after j move up one, so edges[j] is the first that differs.
        assert problem.startswith(f"edges: {n} items != {n - 1} items; first difference: edges[{j}]")
    else:
        assert problem == f"edges: {n} items != {n - 1} items; first extra item edges[{j}]: " \
                          f"{json.dumps(dep['edges'][j])}"


@pytest.mark.parametrize("moved, reported", [(2e-6, True), (5e-7, False)])
def test_comparator_tolerates_a_position_only_within_a_micrometre(dep, moved, reported):
    k = _robot(dep, lambda r: r["status"] == "placed")
    rid, y = dep["robots"][k]["id"], dep["robots"][k]["position"][1]
    changed = _mutated(dep, lambda d: d["robots"][k]["position"].__setitem__(1, y + moved))
    problem = deployment_difference(dep, changed)
    if reported:
        assert problem == f"robots[{k}] (id {rid}).position[1]: {y!r} != {y + moved!r} " \
                          f"(|diff| {abs(y + moved - y):.1e} > 1e-06 m)"
    else:
        assert problem is None


@pytest.mark.parametrize("relative, reported", [(1e-12, False), (1e-6, True)])
def test_comparator_tolerates_a_time_only_in_its_last_bits(dep, relative, reported):
    k = _robot(dep, lambda r: (r["t_arrive"] or 0) > 100)
    rid, t = dep["robots"][k]["id"], dep["robots"][k]["t_arrive"]
    changed = _mutated(dep, lambda d: d["robots"][k].update(t_arrive=t * (1 + relative)))
    problem = deployment_difference(dep, changed)
    if reported:
        assert problem.startswith(f"robots[{k}] (id {rid}).t_arrive: {t!r} != {t * (1 + relative)!r} "
                                  "(relative diff 1.0e-06 > 1e-09, a time)")
    else:
        assert problem is None


def test_comparator_names_a_changed_mission_time(dep):
    changed = _mutated(dep, lambda d: d.update(mission_time_s=d["mission_time_s"] + 1.0))
    assert deployment_difference(dep, changed).startswith("mission_time_s: ")


def test_comparator_names_a_changed_event_host(evs):
    i = _row(evs, "TargetChosen")
    host = evs["events"][i][3]
    changed = _mutated(evs, lambda d: d["events"][i].__setitem__(3, host + 2))
    assert events_difference(evs, changed) == f"events[{i}] (TargetChosen).host: {host} != {host + 2}"


def test_comparator_names_a_changed_step_count_and_time(evs):
    i = _row(evs, "Steps")
    count, t_last = evs["events"][i][2], evs["events"][i][4]
    changed = _mutated(evs, lambda d: d["events"][i].__setitem__(2, count + 1))
    assert events_difference(evs, changed) == f"events[{i}] (Steps).count: {count} != {count + 1}"
    changed = _mutated(evs, lambda d: d["events"][i].__setitem__(4, t_last * (1 + 1e-6)))
    assert events_difference(evs, changed).startswith(f"events[{i}] (Steps).t_last: ")


def test_comparator_names_a_closed_frontier_point(evs):
    i = next(i for i, r in enumerate(evs["events"]) if r[0] == "FrontierChanged" and r[4])
    changed = _mutated(evs, lambda d: d["events"][i][4].__setitem__(0, d["events"][i][4][0] + 1))
    assert events_difference(evs, changed).startswith(f"events[{i}] (FrontierChanged).closed[0]: ")


def test_comparator_names_the_first_missing_event(evs):
    n = len(evs["events"])
    i = _row(evs, "EdgeAdded", after=n // 2)
    changed = _mutated(evs, lambda d: d["events"].pop(i))
    assert events_difference(evs, changed).startswith(
        f"events: {n} items != {n - 1} items; first difference: events[{i}] (EdgeAdded)")


def test_comparator_names_a_changed_count(evs):
    changed = _mutated(evs, lambda d: d["counts"].update(Step=d["counts"]["Step"] + 1))
    assert events_difference(evs, changed) == \
        f"counts.Step: {evs['counts']['Step']} != {evs['counts']['Step'] + 1}"


# ---- the comparator on small trees --------------------------------------------------------------


@pytest.mark.parametrize("expected, actual", [
    ({"position": [30, 30, 0]}, {"position": [30.0, 30.0, 0.0]}),   # JSON int vs float
    ({"host": 3}, {"host": 3.0}),
    ({"weight": math.inf}, {"weight": math.inf}),
    ({"weight": math.nan}, {"weight": math.nan}),
    ({"t": 1000.0}, {"t": 1000.0 + 5e-7}),                            # 5e-10 relative
    ({"x": 1.0}, {"x": 1.0 + 0.9 * LENGTH_ABS_M}),
])
def test_comparator_accepts(expected, actual):
    assert first_difference(expected, actual) is None


@pytest.mark.parametrize("expected, actual, problem", [
    ({"host": 3}, {"host": 4}, "host: 3 != 4"),
    ({"host": 3}, {"host": None}, "host: number 3 != null"),
    ({"ok": True}, {"ok": 1}, "ok: bool true != number 1"),
    ({"status": "placed"}, {"status": "broken"}, 'status: "placed" != "broken"'),
    ({"weight": math.inf}, {"weight": 1e308}, "weight: inf != 1e+308"),
    ({"weight": math.inf}, {"weight": -math.inf}, "weight: inf != -inf"),
    ({"t": 1.0}, {"t": 1.0 + 5e-7}, "t: 1.0 != 1.0000005 (relative diff 5.0e-07 > 1e-09, a time)"),
    ({"t_drop": 0.0}, {"t_drop": 1e-300}, "t_drop: 0.0 != 1e-300 (relative diff 1.0e+00 > 1e-09, a time)"),
    ({"a": 1, "b": 2}, {"a": 1, "c": 2}, "<top>: keys differ: missing 'b'; unexpected 'c'"),
    ({"robots": [{"id": 7, "hops": 1}]}, {"robots": [{"id": 7, "hops": 2}]}, "robots[0] (id 7).hops: 1 != 2"),
])
def test_comparator_reports(expected, actual, problem):
    assert first_difference(expected, actual) == problem

