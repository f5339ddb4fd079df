"""uwcover report: tables and figures from a results file alone."""
from __future__ import annotations

import json

import pytest

from uwcover.analysis.report import write_report
from uwcover.cli import main
from uwcover.sweep.store import ResultStore, read_results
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
                     loc_by_hops=[{"hops": 0, "robots": 2, "mean_m": 0.0, "max_m": 0.0},
                                  {"hops": 2, "robots": 5, "mean_m": 0.5 * sigma, "max_m": 2.0}])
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
    rows, meta = read_results(results)
    written = write_report(rows, tmp_path / "rep", name=results.name, meta=meta)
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


def _old_schema():
    """The results' schema before the list columns: failed_checks a comma-joined string,
    loc_by_hops a JSON object by hop count, no units, no metadata."""
    import pyarrow as pa

    kinds = {str: pa.string(), int: pa.int64(), float: pa.float64(), bool: pa.bool_(), list: pa.string()}
    return pa.schema([(name, kinds[kind]) for name, kind in COLUMNS.items()])


def _old_file(path):
    import pyarrow as pa
    import pyarrow.parquet as pq

    rows = []
    for r in _rows():
        r = dict(r)
        if r["loc_by_hops"] is not None:
            r["loc_by_hops"] = json.dumps({str(f["hops"]): {k: v for k, v in f.items() if k != "hops"}
                                           for f in r["loc_by_hops"]})
        r["failed_checks"] = None if r["passed"] is None else ("" if r["passed"] else "coverage,los_coverage")
        rows.append(r)
    pq.write_table(pa.Table.from_pylist(rows, schema=_old_schema()), path)
    return path


def test_a_results_file_of_the_old_layout_reports_and_resumes(tmp_path):
    import pyarrow.parquet as pq

    old = _old_file(tmp_path / "old.parquet")
    assert pq.read_schema(old).field("loc_by_hops").type == "string"
    rows, meta = read_results(old)
    assert meta == {}   # a file of the old layout has no metadata of its own
    written = write_report(rows, tmp_path / "rep")
    md = (tmp_path / "rep" / "report.md").read_text()
    # The same figures as from a file of this version (the JSON read into its records).
    assert "| paper-open | 0 | 48 | 0 | 0 |" in md and "| paper-open | 2 | 120 | 0.375 | 2 |" in md
    assert {p.name for p in written} >= {"loc_by_hops.png", "holes_by_noise.png"}
    # --resume on it: its rows kept, read into the lists, joined with a new one.
    store = ResultStore(old, resume=True, metadata={"sweep_toml": "scenes = ['paper-open']\n"})
    assert len(store.done_keys()) == 25
    new = dict.fromkeys(COLUMNS)
    new.update(key="new", scene="paper-open", seed=7, passed=False, failed_checks=["downlink"],
               loc_by_hops=[{"hops": 1, "robots": 3, "mean_m": 0.25, "max_m": 0.5}])
    store.write([new])
    assert store.finish() == 26
    table = pq.read_table(old)
    kind = table.schema.field("failed_checks").type
    assert kind.num_fields == 1 and kind.value_type == "string"   # a list of strings
    rows = {r["key"]: r for r in table.to_pylist()}
    assert rows["0-0"]["failed_checks"] == [] and rows["0-2"]["failed_checks"] == ["coverage", "los_coverage"]
    assert rows["bad"]["failed_checks"] is None and rows["new"]["failed_checks"] == ["downlink"]
    assert [f["hops"] for f in rows["0-0"]["loc_by_hops"]] == [0, 2]
    assert rows["0-0"]["loc_by_hops"][1]["mean_m"] == 0.25 and rows["0-0"]["loc_by_hops"][1]["rms_m"] is None
    assert table.schema.metadata[b"sweep_toml"] == b"scenes = ['paper-open']\n"


def test_the_file_says_its_units_version_and_sweep(results):
    import pyarrow.parquet as pq

    from uwcover import __version__

    schema = pq.read_schema(results)
    assert schema.metadata[b"uwcover_version"] == __version__.encode()
    assert schema.field("placement_sigma").metadata == {b"unit": b"m"}
    assert schema.field("hole_volume_m3").metadata == {b"unit": b"m^3"}
    assert schema.field("mission_time_s").metadata == {b"unit": b"s"}
    assert schema.field("seed").metadata is None   # a count has no unit
    hops = schema.field("loc_by_hops").type.value_type
    assert hops.field("max_m").metadata == {b"unit": b"m"} and hops.field("hops").type == "int64"
    # The report says which sweep file made the rows, from the metadata.
    rows, meta = read_results(results)
    assert meta == {"uwcover_version": __version__}
    write_report(rows, results.parent / "rep", meta={**meta, "sweep_toml": "scenes = ['paper']\n"})
    md = (results.parent / "rep" / "report.md").read_text()
    assert f"Written by uwcover {__version__}." in md and "```toml\nscenes = ['paper']\n```" in md


def test_axes_with_one_value_draw_no_figure_and_say_so(tmp_path):
    # One policy, one sigma, one K: three tables, no figure but the hops one (0 and 2 hops).
    store = ResultStore(tmp_path / "one.parquet")
    store.write([r for r in _rows() if r.get("policy") in ("first", None) and r.get("placement_sigma") in (1.0, None)
                 and r.get("breaks") in (0, None)])
    store.finish()
    said = []
    written = write_report(read_results(tmp_path / "one.parquet")[0], tmp_path / "rep", say=said.append)
    assert {p.name for p in written} == {"report.md", "loc_by_hops.png"}
    md = (tmp_path / "rep" / "report.md").read_text()
    assert "| paper-open | first | 3 | 27 | 26.5 | 27.5 | 26 | 28 |" in md   # the table stays
    assert said == ["Figure of robots against policy skipped: policy has one value (first) in these rows.",
                    "Figure of hole volume against placement noise skipped: placement_sigma has one value "
                    "(1.0 m) in these rows.",
                    "Figure of the verified share against failures skipped: breaks (K) has one value (0) "
                    "in these rows."]
    assert all(line in md for line in said)
