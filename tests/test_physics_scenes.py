"""The bundled scenes of the physics beyond the paper (docs/physics.md): each deploys and
verifies at 1 m voxels, and shows the figure it was made for."""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from tests.conftest import SCENES
from uwcover import pipeline
from uwcover.algorithm.acoustics import closing_range_m
from uwcover.events import Finished
from uwcover.sim.engine import Engine
from uwcover.sinks.figure import link_margins, physics_lines


def _deploy(name: str):
    scene = pipeline.load(SCENES / f"{name}.toml")
    return scene, pipeline.deploy(scene, resolution=1.0)


def _link_lengths(dep) -> np.ndarray:
    pos = {r.id: np.array(r.position, dtype=float) for r in dep.placed()}
    return np.array([np.linalg.norm(pos[int(a)] - pos[int(b)]) for a, b, _ in dep.edges])


def test_harbour_ranges_links_reach_beyond_sensing_and_close_the_budget():
    scene, result = _deploy("harbour-ranges")
    assert result.passed, result.verdict.failed_checks
    dep = result.deployment
    assert {(r.r_d, r.r_c) for r in dep.robots} == {(16.0, 50.0)}
    cap = closing_range_m(scene.acoustics)  # Thorp: the same at every depth
    assert cap == pytest.approx(35.399, abs=1e-3)
    lengths = _link_lengths(dep)
    # The network uses r_c: links longer than any robot senses (r_d = 16 m), none beyond
    # where the harbour's noise lets the budget close (r_c = 50 m is capped).
    assert (lengths > 16.0).sum() > len(lengths) // 4
    assert lengths.max() <= cap and lengths.max() > 30.0
    budget = result.verdict.checks["link_budget"]
    assert budget.status == "pass" and budget.figures["failing"] == 0
    assert 0.0 <= budget.figures["min_margin_db"] < 1.0
    # The figure's margins (the engine's formulas) are the verifier's (its own copy).
    _, margins = link_margins(dep, scene)
    assert margins.min() == pytest.approx(budget.figures["min_margin_db"], abs=1e-9)
    assert any(line.startswith("link budget") and "35.4 m" in line for line in physics_lines(dep, scene))


def _leg_time(a, b, speed, c) -> float:
    """The test's own ground speed on a leg a -> b holding the track in a uniform current c."""
    d = np.asarray(b, float) - np.asarray(a, float)
    length = float(np.linalg.norm(d))
    if length == 0.0:
        return 0.0
    e = d / length
    along = float(np.dot(c, e))
    across = np.asarray(c, float) - along * e
    return length / (math.sqrt(speed ** 2 - float(np.dot(across, across))) + along)


def _transit_s(record, dt: float, c) -> float:
    """What a robot's transit takes in whole dt steps: ceil(sum of |leg| / g over its legs)."""
    legs = sum(_leg_time(a, b, record.speed, c) for a, b in zip(record.path[:-1], record.path[1:]))
    return dt * math.ceil(legs / dt - 1e-12) if legs > 0 else 0.0


def test_tidal_channel_takes_longer_by_the_time_its_legs_take_against_the_ebb():
    scene, result = _deploy("tidal-channel")
    assert result.passed, result.verdict.failed_checks
    c = np.array(scene.current.velocity)
    flowing = Engine(scene).run()
    still = Engine(dataclasses.replace(scene, current=None)).run()
    # One ship, decisions that do not hang on time: the same targets, later.
    assert [r.target for r in flowing.robots] == [r.target for r in still.robots]
    moved = [r for r in flowing.placed() if len(r.path) > 1]
    for r in moved:
        assert r.t_arrive - r.t_drop == pytest.approx(_transit_s(r, scene.dt, c), abs=1e-6), r.id
    delay = sum(_transit_s(r, scene.dt, c) - _transit_s(r, scene.dt, np.zeros(3)) for r in moved)
    assert delay > 0.2 * still.mission_time_s
    assert flowing.mission_time_s - still.mission_time_s == pytest.approx(delay, abs=1e-6)


def test_survey_budget_keeps_small_batteries_aboard_and_none_overdrawn():
    scene, result = _deploy("survey-budget")
    assert result.passed, result.verdict.failed_checks
    energy = result.verdict.checks["energy"]
    assert energy.status == "pass" and energy.figures["lowest_left_j"] >= 0.0
    events = []
    dep = Engine(scene, events.append).run()
    (finished,) = [e for e in events if isinstance(e, Finished)]
    assert finished.extra["refused_energy"] > 0
    small = [r for r in dep.robots if r.index % 2 == 0]
    assert any(r.status == "in_ship" for r in small)
    for r in dep.robots:
        assert r.energy_used_j + r.energy_left_j == pytest.approx(scene.ships[0].robots[r.index - 1].energy_j)
        # Still water: 10 J a metre of path, then 1 J a ping, a whole number of them.
        length = float(np.linalg.norm(np.diff(np.array(r.path, dtype=float).reshape(-1, 3), axis=0), axis=1).sum())
        pings = r.energy_used_j - 10.0 * length
        assert pings >= -1e-6 and abs(pings - round(pings)) < 1e-6, r.id
        if r.status == "placed":
            assert round(pings) >= 1   # its broadcast at least
