"""The shipped blueprint, read back from the .rrd: it opens on the final state (the time
panel follows the newest data), obstacles and a seabed are translucent and every hole keeps
its label in the 3D view, and the verdict is a text document short enough to show whole."""
from __future__ import annotations


import pytest

from tests.rrd import blueprint_rows, chunks_by_entity, rows
from tests.scene_files import tiny_doc, to_toml
from uwcover.sinks.palette import OBSTACLE_COLOR
from uwcover.sinks.recording import (HOLE_BOXES, OBSTACLE_VIEW_ALPHA, VERDICT, VERDICT_TEXT, Recorder,
                                     blueprint, verdict_text)


@pytest.fixture(scope="module")
def saved(tmp_path_factory):
    path = tmp_path_factory.mktemp("bp") / "layout.rbl"
    blueprint().save("uwcover", str(path))
    return blueprint_rows(path)


def _one(store, component: str):
    (value,) = [v for c in store.values() for v in c.get(component, [])]
    return value


def test_it_opens_on_the_final_state(saved):
    # "following": the cursor stands on the newest data, the end of the run once the file is in.
    from rerun.blueprint.components import PlayState

    assert _one(saved, "TimePanelBlueprint:play_state") == [PlayState.Following.value]
    assert _one(saved, "TimePanelBlueprint:timeline") == ["sim_time"]


def test_obstacles_are_translucent_and_holes_keep_their_labels(saved):
    overrides = {}
    for entity, components in saved.items():
        if "/ViewContents/overrides/" in entity:
            target = "/" + entity.split("/ViewContents/overrides/")[1].split("/visualizers")[0].lstrip("/")
            for name, values in components.items():
                overrides[(target, name)] = values[0]
    albedo = overrides[("/world/obstacles", "Mesh3D:albedo_factor")]
    albedo = albedo[0] if isinstance(albedo, list) else albedo
    assert albedo & 0xFF == OBSTACLE_VIEW_ALPHA < 128  # alpha, of 255
    assert albedo >> 8 == (OBSTACLE_COLOR[0] << 16 | OBSTACLE_COLOR[1] << 8 | OBSTACLE_COLOR[2])
    for path in HOLE_BOXES:
        assert overrides[("/" + path, "Boxes3D:show_labels")] in (True, [True]), path


def test_the_verdict_is_a_short_document_and_the_summary_stays_in_the_log(tmp_path):
    import verify
    from uwcover.deployment import read_robots_csv
    from uwcover.pipeline import load

    scene_file = tmp_path / "tiny.toml"
    scene_file.write_text(to_toml(tiny_doc()))
    scene = load(scene_file)
    csv = tmp_path / "one.csv"
    csv.write_text("x,y,z,r_dc\n30,30,0,50\n")  # one robot: holes in the deep corners
    verdict = verify.check(read_robots_csv(csv), scene, resolution=4.0, los=False)
    rrd = tmp_path / "v.rrd"
    recorder = Recorder(scene, rrd=rrd)
    recorder.verdict(verdict)
    recorder.close()
    ent = chunks_by_entity(rrd)
    (_, (text,)), = rows(ent[VERDICT_TEXT], "TextDocument:text")
    assert text == verdict_text(verdict)
    lines = [line for line in text.splitlines() if line]
    assert lines[0] == verdict.summary().splitlines()[0] and lines[0].startswith("verify: FAIL")
    assert len(lines) <= 5 and all(len(line) <= 260 for line in lines)  # room for it whole
    for name in verdict.checks:
        assert f"`{name}`" in lines[1], name
    biggest = verdict.holes.holes[0]
    assert lines[2].startswith(f"- largest holes: {biggest.volume_m3:,.1f} m^3 at (")
    (_, (summary,)), = rows(ent[VERDICT], "TextLog:text")
    assert summary == verdict.summary()  # every note, in the event log
