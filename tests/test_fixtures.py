"""The engine reproduces the stored reference deployments byte for byte (tests/fixtures/).

A speed-up must not change what the engine does. After a deliberate change to the algorithm,
regenerate them with ``python tests/fixtures/make_fixtures.py`` and commit them with it.
"""
from __future__ import annotations

import pytest

from tests.fixtures.make_fixtures import CASES, HERE, run_case


@pytest.mark.parametrize("name, path, seed, overrides", CASES, ids=[c[0] for c in CASES])
def test_engine_reproduces_stored_deployment(name, path, seed, overrides):
    dep_text, ev_text = run_case(path, seed, overrides)
    assert dep_text == (HERE / f"{name}.json").read_text(), f"{name}: deployment changed"
    assert ev_text == (HERE / f"{name}.events.json").read_text(), f"{name}: events changed"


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
