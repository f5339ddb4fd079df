"""The recording's physics layers: the current's arrows, the links' acoustic margins, the
sensing sphere at r_d with separate ranges; and a scene without those keys records as before."""
from __future__ import annotations

import copy

import numpy as np
import pytest

from tests.recording_cases import F32, hand_made_run, record, state_at
from tests.rrd import chunks_by_entity, column, last_per_instant, unpack
from uwcover.algorithm.acoustics import margin_db
from uwcover.scene import parse_scene
from uwcover.sinks.recording import (CURRENT, CURRENT_FILL, CURRENT_GRID, MARGIN_SPAN_DB, MARGINS,
                                     current_grid, margin_colors)

TINY = {
    "name": "tiny", "seed": 3, "dt": 1.0,
    "workspace": {"min": [0, 0, 0], "max": [40, 40, 40]},
    "ships": [{"name": "p1", "position": [5, 5, 0], "manifest": [{"r_dc": 10, "speed": 2}], "robots": 3},
              {"name": "p2", "position": [35, 35, 0], "manifest": [{"r_dc": 12, "speed": 3}], "robots": 2}],
    "obstacles": [{"type": "sphere", "center": [30, 10, 30], "radius": 4}],
}
# Francois-Garrison's absorption depends on depth: the margin must take the link's mean depth.
ACOUSTICS = {"frequency_khz": 10.0, "source_level_db": 150.0, "detection_threshold_db": 10.0,
             "absorption": "francois-garrison"}


def scene_with(**keys):
    doc = copy.deepcopy(TINY)
    doc.update(keys)
    return parse_scene(doc)


def tables(path) -> dict[str, list]:
    """Every chunk's columns but its row ids, per entity: what two recordings must share."""
    out = {}
    for name, chunks in chunks_by_entity(path).items():
        if name == "__properties":  # the recording's start time (wall clock)
            continue
        out[name] = [{k: b.column(k).to_pylist() for k in b.schema.names if k != "rerun.controls.RowId"
                      and not k.startswith("rerun.")} for b in (c.to_record_batch() for c in chunks)]
    return out


def test_current_arrows_follow_a_depth_profile(tmp_path):
    # u falls from 0.2 m/s at the surface to 0 at 40 m; v grows from 0 to 0.3 m/s.
    scene = scene_with(current={"profile": [[0, 0.2, 0, 0], [40, 0, 0.3, 0]]})
    s, events = hand_made_run()
    ent = chunks_by_entity(record(tmp_path, events, scene))
    origins = np.array(column(ent[CURRENT], "Arrows3D:origins"))
    vectors = np.array(column(ent[CURRENT], "Arrows3D:vectors"))
    assert len(origins) == len(vectors) == CURRENT_GRID ** 3 == 125
    cell = 40.0 / CURRENT_GRID
    np.testing.assert_allclose(np.sort(np.unique(origins[:, 0])), (np.arange(5) + 0.5) * cell, atol=F32)
    z = origins[:, 2]
    want = np.stack([0.2 * (1 - z / 40), 0.3 * z / 40, 0 * z], axis=1)  # the profile, by hand
    unit = vectors / np.linalg.norm(vectors, axis=1, keepdims=True)
    np.testing.assert_allclose(unit, want / np.linalg.norm(want, axis=1, keepdims=True), atol=1e-5)
    # One scale for all: the fastest arrow spans CURRENT_FILL of a cell.
    lengths, speeds = np.linalg.norm(vectors, axis=1), np.linalg.norm(want, axis=1)
    np.testing.assert_allclose(lengths / speeds, lengths.max() / speeds.max(), rtol=1e-5)
    assert lengths.max() == pytest.approx(CURRENT_FILL * cell, rel=1e-6)
    assert all(c.is_static for c in ent[CURRENT])


def test_uniform_current_gives_equal_arrows(tmp_path):
    scene = scene_with(current={"velocity": [0.0, -0.5, 0.1]})
    ent = chunks_by_entity(record(tmp_path, hand_made_run()[1], scene))
    vectors = np.array(column(ent[CURRENT], "Arrows3D:vectors"))
    assert vectors.shape == (125, 3)
    want = np.array([0.0, -0.5, 0.1]) / np.linalg.norm([0.0, -0.5, 0.1]) * CURRENT_FILL * 8.0
    np.testing.assert_allclose(vectors, np.broadcast_to(want, vectors.shape), atol=1e-5)


def test_current_grid_cells():
    g = current_grid([0, 0, 0], [10, 20, 30], 2)
    assert g.shape == (8, 3)
    np.testing.assert_allclose(g[0], [2.5, 5, 7.5])
    np.testing.assert_allclose(g[-1], [7.5, 15, 22.5])


def test_link_margins_equal_the_budget_per_link(tmp_path):
    scene = scene_with(acoustics=ACOUSTICS)
    _, events = hand_made_run()
    ent = chunks_by_entity(record(tmp_path, events, scene))
    margins = last_per_instant(ent[MARGINS], "margin_db")
    strips = last_per_instant(ent[MARGINS], "LineStrips3D:strips")
    colors = last_per_instant(ent[MARGINS], "LineStrips3D:colors")
    labels = last_per_instant(ent[MARGINS], "LineStrips3D:labels")
    assert len(margins) >= 3  # a row per change of the graph
    checked = 0
    for t, got in margins.items():
        s = state_at(events, t)
        pairs = sorted({(min(a, b), max(a, b)) for a, b in s["edges"]})
        a = np.array([s["where"][p] for p, _ in pairs]).reshape(-1, 3)
        b = np.array([s["where"][q] for _, q in pairs]).reshape(-1, 3)
        want = margin_db(scene.acoustics, np.linalg.norm(b - a, axis=1), 0.5 * (a[:, 2] + b[:, 2]))
        np.testing.assert_allclose(got, np.atleast_1d(want), rtol=0, atol=1e-9)
        np.testing.assert_allclose(np.array(strips[t]).reshape(-1, 2, 3), np.stack([a, b], axis=1), atol=F32)
        assert colors[t] == margin_colors(np.atleast_1d(want)).tolist()
        assert labels[t] == [f"{m:.1f} dB" for m in np.atleast_1d(want)]
        checked += len(pairs)
    assert checked >= 5


def test_margin_colors_run_red_yellow_green():
    got = [unpack(int(c)) for c in margin_colors(np.array([-3.0, 0.0, MARGIN_SPAN_DB / 2, MARGIN_SPAN_DB, 99.0]))]
    assert got == [(255, 0, 0), (255, 0, 0), (255, 255, 0), (0, 255, 0), (0, 255, 0)]


def test_separate_ranges_draw_the_sensing_sphere(tmp_path):
    doc = copy.deepcopy(TINY)
    doc["sensing"] = {"ranges": "separate"}
    doc["ships"][0]["manifest"] = [{"r_d": 14, "r_c": 10, "speed": 2}]   # r_dc = 10, sphere 14
    doc["ships"][1]["manifest"] = [{"r_d": 9, "r_c": 12, "speed": 3}]    # r_dc = 9, sphere 9
    scene = parse_scene(doc)
    _, events = hand_made_run()
    ent = chunks_by_entity(record(tmp_path, events, scene))
    final_t = max(last_per_instant(ent["world/robots"], "Ellipsoids3D:half_sizes"))
    s = state_at(events, final_t)
    working = [r for r in sorted(s["placed"]) if r not in s["broken"]]
    halves = last_per_instant(ent["world/robots"], "Ellipsoids3D:half_sizes")[final_t]
    want = [[14.0] * 3 if s["ship"][r] == 0 else [9.0] * 3 for r in working]
    np.testing.assert_allclose(np.array(halves).reshape(-1, 3), want, atol=1e-6)


def test_absent_keys_record_as_before(tmp_path):
    paper = record(tmp_path / "a", hand_made_run()[1], parse_scene(copy.deepcopy(TINY)))
    # Separate ranges that coincide with r_dc: the same rows, chunk for chunk.
    doc = copy.deepcopy(TINY)
    doc["sensing"] = {"ranges": "separate"}
    same = record(tmp_path / "b", hand_made_run()[1], parse_scene(doc))
    a, b = tables(paper), tables(same)
    assert CURRENT not in a and MARGINS not in a
    assert a == b
    # And the physics layers add their entities and a log line, nothing else.
    both = tables(record(tmp_path / "c", hand_made_run()[1],
                         scene_with(acoustics=ACOUSTICS, current={"velocity": [0.1, 0, 0]})))
    assert set(both) - set(a) == {CURRENT, MARGINS}
    assert {k: v for k, v in both.items() if k not in (CURRENT, MARGINS, "log")} == \
        {k: v for k, v in a.items() if k != "log"}
