"""uwcover report: tables and figures from a results file alone."""
from __future__ import annotations

import json

import pytest

from uwcover.analysis.report import write_report
from uwcover.cli import main
from uwcover.sweep.store import ResultStore
from uwcover.sweep.task import COLUMNS


def _rows() -> list[dict]:
    rows = []
    for k, (policy, sigma, breaks) in enumerate((p, s, b) for p in ("first", "random")
                                                 for s in (0.5, 1.0) for b in (0, 2)):
        for seed in range(3):
            r = dict.fromkeys(COLUMNS)
            holes = 0 if (breaks == 0 and seed < 2) else 2
            r.update(key=f"{k}-{seed}", scene="paper-open", mode="deploy", seed=seed, policy=policy,
                     placement_sigma=sigma, breaks=breaks, repair=False, verify=True,
                     robots_dropped=26 + seed + (policy == "random"), mission_time_s=900.0 + seed,
                     exhausted=False, hole_volume_m3=64.0 * holes * sigma, hole_count=holes,
                     los_hole_volume_m3=128.0 * holes, downlink_ok=True, passed=holes == 0,
                     loc_by_hops=json.dumps({"0": {"robots": 2, "mean_m": 0.0, "max_m": 0.0},
                                             "2": {"robots": 5, "mean_m": 0.5 * sigma, "max_m": 2.0}}))
            rows.append(r)
    bad = dict.fromkeys(COLUMNS)
    bad.update(key="bad", scene="paper-open", seed=99, error="RuntimeError: boom")
    return rows + [bad]


@pytest.fixture
def results(tmp_path):
    store = ResultStore(tmp_path / "r.parquet")
    store.write(_rows())
    store.finish()
    return tmp_path / "r.parquet"


def test_the_report_answers_each_question_with_a_table_and_a_figure(results, tmp_path):
    written = write_report(results, tmp_path / "rep")
    names = {p.name for p in written}
    assert names == {"report.md", "robots_by_policy.png", "holes_by_noise.png", "verified_by_failures.png",
                     "loc_by_hops.png"}
    assert all(p.stat().st_size > 1000 for p in written if p.suffix == ".png")
    md = (tmp_path / "rep" / "report.md").read_text()
    assert "25 tasks, 24 ran, 1 failed" in md and "RuntimeError: boom" in md
    # robots: 'first' drops 26, 27, 28 over the three seeds (in both sigmas and both K)
    assert "| paper-open | first | 12 | 27 | 26 | 28 | 26 | 28 |" in md
    # K = 0: 2 of 3 seeds hole-free in every group; K = 2: none
    assert "| paper-open | off | 0 | 12 | 0.667 | 0.667 |" in md
    assert "| paper-open | off | 2 | 12 | 0 | 0 |" in md
    # hops: 2 robots at 0 hops in each of the 24 rows; error at 2 hops averaged over sigmas
    assert "| paper-open | 0 | 48 | 0 | 0 |" in md and "| paper-open | 2 | 120 | 0.375 | 2 |" in md


def test_report_command_and_a_file_that_is_not_results(results, tmp_path, capsys):
    assert main(["report", str(results), "-o", str(tmp_path / "rep")]) == 0
    assert "report.md" in capsys.readouterr().out
    junk = tmp_path / "junk.parquet"
    junk.write_text("not parquet")
    assert main(["report", str(junk), "-o", str(tmp_path / "rep2")]) == 2
    assert "cannot read it as Parquet" in capsys.readouterr().err
