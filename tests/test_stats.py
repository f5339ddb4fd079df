"""uwcover stats: Section 4's figures over seeds, as a small sweep; the same numbers as a
plain loop of engine runs (the README's tables come from it)."""
from __future__ import annotations

import json

import pyarrow.parquet as pq

from tests.conftest import SCENES
from uwcover.analysis.stats import STATS_HEADER, stats_from_rows
from uwcover.cli import main
from uwcover.pipeline import load
from uwcover.sim.engine import run
from uwcover.sweep.studies import seed_stats

PAPER_OPEN = SCENES / "paper-open.toml"


def test_the_sweep_gives_the_numbers_of_a_loop_of_runs():
    scene = load(PAPER_OPEN)
    got = seed_stats(scene, 3, "nearest_ship")
    loop = [run(scene.with_(seed=scene.seed + k, policy="nearest_ship")) for k in range(3)]
    assert got.seeds == (1, 2, 3)
    assert got.dropped == tuple(sum(s.dropped for s in d.ships) for d in loop)
    assert got.moved == tuple(sum(r.host is not None for r in d.robots) for d in loop)
    assert got.mission_times == tuple(float(d.mission_time_s) for d in loop)
    assert got.statuses == tuple(d.status for d in loop)


def test_rows_in_any_order_give_the_same_figures():
    rows = [{"seed": s, "robots_dropped": 30 + s, "robots_moved": 28 + s, "mission_time_s": 900.0 + s,
             "status": "complete"} for s in (3, 1, 2)]
    st = stats_from_rows(rows, "first")
    assert st.seeds == (1, 2, 3) and st.moved == (29, 30, 31)


def test_stats_prints_its_table_and_writes_json_and_parquet(tmp_path, capsys):
    out, js = tmp_path / "rows.parquet", tmp_path / "stats.json"
    assert main(["stats", str(PAPER_OPEN), "--seeds", "2", "--json", str(js), "--out", str(out)]) == 0
    printed = capsys.readouterr().out.splitlines()
    assert printed[1] == STATS_HEADER and printed[2].startswith("first")
    doc = json.loads(js.read_text())
    assert doc["schema"] == "uwcover.stats/1" and doc["policies"][0]["seeds"] == [1, 2]
    table = pq.read_table(out)
    assert table.num_rows == 2 and table.column("robots_moved").to_pylist() == doc["policies"][0]["robots_moved"]
    assert table.column("verify").to_pylist() == [False, False]


def test_json_to_stdout_is_the_json_alone(capsys):
    assert main(["stats", str(PAPER_OPEN), "--seeds", "1", "--json", "-"]) == 0
    assert json.loads(capsys.readouterr().out)["policies"][0]["statuses"] == ["complete"]
