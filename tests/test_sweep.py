"""uwcover.sweep: sweep files, tasks, Parquet results with resume, and Dask clusters (a
local one of 2 workers, shared by the tests here). Paper-open at 4 m voxels: fast."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from tests.conftest import ROOT, SCENES
from tests.processes import ended_children, spawned
from uwcover.cli import main
from uwcover.errors import InputError
from uwcover.sweep import execute, studies
from uwcover.sweep.execute import InProcess, OnDask, local_cluster, run_tasks
from uwcover.sweep.spec import load_sweep
from uwcover.sweep.store import ResultStore
from uwcover.sweep.task import COLUMNS, run_task

#: Columns that say how a task ran (timings, which process), not what it found.
HOW = {"engine_s", "verify_s", "task_s", "worker"}


def sweep_file(tmp_path: Path, axes: str, scenes: str = '["paper-open.toml"]') -> Path:
    (tmp_path / "paper-open.toml").write_bytes((SCENES / "paper-open.toml").read_bytes())
    path = tmp_path / "s.sweep.toml"
    path.write_text(f"scenes = {scenes}\n[axes]\n{axes}\n")
    return path


EIGHT = 'seed = {start = 0, count = 4}\npolicy = ["first", "random"]\nresolution = 4.0'


def same_rows(a: list[dict], b: list[dict]) -> None:
    """Row by row, every column but the timings; floats to 1e-9 relative."""
    assert [r["key"] for r in a] == [r["key"] for r in b]
    for x, y in zip(a, b):
        for col in set(COLUMNS) - HOW:
            if isinstance(x[col], float):
                assert x[col] == pytest.approx(y[col], rel=1e-9, abs=1e-12), col
            else:
                assert x[col] == y[col], col


@pytest.fixture(scope="module")
def cluster():
    """A local cluster of 2 workers, started with OMP_NUM_THREADS=4 in this process's
    environment (the workers must get 1 all the same)."""
    # ended_children: the nannies and workers end even when the cluster does not come up
    # or does not close.
    with ended_children():
        saved = os.environ.get("OMP_NUM_THREADS")
        os.environ["OMP_NUM_THREADS"] = "4"
        try:
            where = local_cluster(2)
        finally:
            if saved is None:
                os.environ.pop("OMP_NUM_THREADS")
            else:
                os.environ["OMP_NUM_THREADS"] = saved
        try:
            where.client.wait_for_workers(2, timeout=120)
            yield where
        finally:
            where.close()


# -- the sweep file -----------------------------------------------------------------------

def test_a_sweep_file_is_every_combination_with_stable_keys(tmp_path):
    sweep = load_sweep(sweep_file(tmp_path, EIGHT))
    assert len(sweep.tasks) == 8
    assert {(t["seed"], t["policy"]) for t in sweep.tasks} == {(s, p) for s in range(4) for p in ("first", "random")}
    assert len({t["key"] for t in sweep.tasks}) == 8
    (tmp_path / "elsewhere").mkdir()
    again = load_sweep(sweep_file(tmp_path / "elsewhere", EIGHT))
    assert [t["key"] for t in again.tasks] == [t["key"] for t in sweep.tasks]  # moved: same keys


def test_seed_count_alone_starts_at_the_scenes_seed(tmp_path):
    sweep = load_sweep(sweep_file(tmp_path, "seeds = {count = 3}"))
    assert [t["seed"] for t in sweep.tasks] == [1, 2, 3]  # paper-open.toml has seed = 1


@pytest.mark.parametrize("axes, key, problem", [
    ("colour = [1, 2]", "axes.colour", "unknown axis"),
    ("policy = []", "axes.policy", "empty axis"),
    ("margin = [1.0, \"wide\"]", "axes.margin[1]", "must be a number"),
    ("policy = [\"first\", \"best\"]", "axes.policy[1]", "policy.frontier"),
    ("seed = {start = 0, count = 0}", "axes.seed.count", "must be an integer >= 1"),
    ("robots_per_ship = 0", "axes.robots_per_ship", "must be >= 1"),
])
def test_a_bad_sweep_file_names_the_file_the_key_and_the_problem(tmp_path, axes, key, problem):
    path = sweep_file(tmp_path, axes)
    with pytest.raises(InputError) as err:
        load_sweep(path)
    assert err.value.path == str(path) and err.value.key == key and problem in err.value.problem


def test_an_unknown_scene_file_is_named(tmp_path):
    path = sweep_file(tmp_path, "seed = 1", scenes='["paper-open.toml", "nowhere.toml"]')
    with pytest.raises(InputError, match=r"scenes\[1\]: no such scene file: nowhere.toml"):
        load_sweep(path)


def test_a_bundled_scene_by_name(tmp_path):
    """``scenes = ["paper-open"]`` with no such file beside the sweep file: the bundled
    scene, as ``uwcover run paper-open`` reads it; a file of that name beside it wins."""
    from uwcover import bundled

    path = tmp_path / "s.sweep.toml"
    path.write_text('scenes = ["paper-open", "paper"]\n[axes]\nseed = 1\n')
    sweep = load_sweep(path)
    assert sweep.scenes == (bundled.resolve("paper-open"), bundled.resolve("paper"))
    assert [t["label"] for t in sweep.tasks] == ["paper-open", "paper"]
    assert sweep.tasks[0]["scene_file"] == str(bundled.resolve("paper-open").resolve())
    from tests.scene_files import tiny_doc, to_toml

    (tmp_path / "paper").write_text(to_toml(tiny_doc("mine")))
    assert load_sweep(path).scenes[1] == (tmp_path / "paper").resolve()   # the file beside it
    path.write_text('scenes = ["paper-opne"]\n[axes]\nseed = 1\n')
    with pytest.raises(InputError, match=r"scenes\[0\]: no such scene file: paper-opne, and no bundled "
                       r"scene 'paper-opne'; bundled scenes: .*paper-open"):
        load_sweep(path)
    path.write_text('scenes = ["paper.sweep"]\n[axes]\nseed = 1\n')   # a bundled sweep is no scene
    with pytest.raises(InputError, match=r"scenes\[0\]: no such scene file: paper.sweep"):
        load_sweep(path)


def test_the_results_carry_the_sweep_file_and_list_columns(tmp_path):
    path = sweep_file(tmp_path, "seed = 1\nresolution = 4.0")
    out = tmp_path / "r.parquet"
    assert main(["sweep", str(path), "--out", str(out), "--workers", "0"]) == 0
    table = pq.read_table(out)
    assert table.schema.metadata[b"sweep_toml"] == path.read_bytes()
    (row,) = table.to_pylist()
    assert row["passed"] is not None and (row["failed_checks"] == []) == row["passed"]
    hops = row["loc_by_hops"]
    assert [f["hops"] for f in hops] == sorted(f["hops"] for f in hops) and hops[0]["hops"] == 0
    assert sum(f["robots"] for f in hops) == row["robots_placed"]
    assert max(f["max_m"] for f in hops) == pytest.approx(row["loc_max_m"], rel=1e-12)


@pytest.mark.parametrize("axes, key", [("colour = [1, 2]", "axes.colour"), ("policy = []", "axes.policy"),
                                       ("margin = [\"wide\"]", "axes.margin[0]")])
def test_a_malformed_sweep_file_exits_2_with_one_line(tmp_path, axes, key):
    path = sweep_file(tmp_path, axes)
    proc = subprocess.run([sys.executable, "-m", "uwcover", "sweep", str(path), "--out", str(tmp_path / "r.parquet")],
                          capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"uwcover: {path}: {key}: "), proc.stderr
    assert "Traceback" not in proc.stderr and not (tmp_path / "r.parquet").exists()


# -- tasks and the store ------------------------------------------------------------------

def test_a_task_that_fails_is_a_row_with_its_error(tmp_path):
    (task,) = load_sweep(sweep_file(tmp_path, "seed = 1\nresolution = 4.0")).tasks
    row = run_task({**task, "scene_file": str(tmp_path / "gone.toml")})
    assert row["error"].startswith("InputError") and "gone.toml" in row["error"]
    assert row["key"] == task["key"] and row["seed"] == 1 and row["status"] is None


def test_an_existing_out_is_refused_without_resume(tmp_path):
    path = sweep_file(tmp_path, "seed = 1\nresolution = 4.0")
    out = tmp_path / "r.parquet"
    out.write_bytes(b"precious")
    assert main(["sweep", str(path), "--out", str(out), "--workers", "0"]) == 2
    assert out.read_bytes() == b"precious"


def test_rows_stream_to_parts_and_join_into_one_parquet_file(tmp_path):
    tasks = load_sweep(sweep_file(tmp_path, "seed = {count = 3}\nresolution = 4.0")).tasks
    store = ResultStore(tmp_path / "r.parquet")
    seen = []

    def write(rows):
        store.write(rows)
        seen.append(pq.read_table(store.parts).num_rows)  # readable while the sweep runs

    run_tasks(tasks, InProcess(), on_rows=write, collect=False)
    assert seen == [1, 2, 3]
    assert store.finish() == 3 and not store.parts.exists()
    table = pq.read_table(tmp_path / "r.parquet")
    assert table.column_names == list(COLUMNS) and table.column("error").null_count == 3


# From the fourth task on, each waits before it runs: the sweep cannot end before the test has
# seen three rows and interrupted it. Without it, on a busy machine (parallel tests) all twelve
# tasks could end between two looks at the folder, and the sweep exited 0.
HOLD_AFTER_THREE = """
import time
import uwcover.sweep.execute as execute
_run_task, _calls = execute.run_task, []
def run_task(task):
    _calls.append(task)
    if len(_calls) > 3:
        time.sleep(60)
    return _run_task(task)
execute.run_task = run_task
"""


def test_an_interrupted_sweep_resumes_with_no_row_twice_and_none_missing(tmp_path):
    path = sweep_file(tmp_path, 'seed = {start = 0, count = 12}\nresolution = 4.0')
    out = tmp_path / "r.parquet"
    code = f"import sys\n{HOLD_AFTER_THREE}\nfrom uwcover.cli import main\nsys.exit(main())"
    with spawned([sys.executable, "-c", code, "sweep", str(path), "--out", str(out), "--workers", "0"],
                 stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT) as proc:
        parts = tmp_path / "r.parquet.parts"
        deadline = time.monotonic() + 60
        while len(list(parts.glob("part-*.parquet"))) < 3 and time.monotonic() < deadline and proc.poll() is None:
            time.sleep(0.02)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130 and "Traceback" not in err, err
    first = pq.read_table(parts).column("key").to_pylist()
    assert 3 <= len(first) < 12 and not out.exists()

    assert main(["sweep", str(path), "--out", str(out), "--workers", "0"]) == 2  # no --resume: refused
    assert main(["sweep", str(path), "--out", str(out), "--workers", "0", "--resume"]) == 0
    keys = pq.read_table(out).column("key").to_pylist()
    assert sorted(keys) == sorted(t["key"] for t in load_sweep(path).tasks)  # none twice, none missing
    assert main(["sweep", str(path), "--out", str(out), "--workers", "0", "--resume"]) == 0  # nothing left
    assert pq.read_table(out).num_rows == 12


# -- on Dask ------------------------------------------------------------------------------

def test_workers_run_one_thread_pools(cluster):
    env = cluster.client.run(lambda: [os.environ.get(k) for k in execute.ONE_THREAD])
    assert len(env) == 2 and all(v == ["1", "1", "1"] for v in env.values())
    hosts = {addr.split("://")[1].rsplit(":", 1)[0] for addr in env}
    assert hosts == {"127.0.0.1"}
    assert cluster.client.scheduler_info()["address"].startswith("tcp://127.0.0.1:")


def test_a_sweep_on_two_workers_gives_the_rows_of_this_process(tmp_path, cluster):
    tasks = load_sweep(sweep_file(tmp_path, EIGHT)).tasks
    here = run_tasks(tasks, InProcess())
    there = run_tasks(tasks, cluster)
    assert len({r["worker"] for r in there}) == 2  # both workers took tasks
    assert all(r["error"] is None for r in here)
    same_rows(here, there)


def test_a_killed_worker_loses_no_row(tmp_path, cluster):
    tasks = load_sweep(sweep_file(tmp_path, 'seed = {start = 10, count = 8}\nresolution = 2.0')).tasks
    pids = cluster.client.run(os.getpid)
    killed = []

    def kill_one(rows):
        if not killed:
            pid = next(iter(pids.values()))
            os.kill(pid, signal.SIGKILL)  # a real crash: the nanny starts a new worker
            killed.append(pid)

    rows = run_tasks(tasks, cluster, on_rows=kill_one)
    assert killed and [r["key"] for r in rows] == [t["key"] for t in tasks]
    assert all(r["error"] is None for r in rows), [r["error"] for r in rows]
    cluster.client.wait_for_workers(2, timeout=60)


def test_ctrl_c_on_a_cluster_then_resume(tmp_path, cluster):
    tasks = load_sweep(sweep_file(tmp_path, EIGHT)).tasks
    store = ResultStore(tmp_path / "r.parquet")
    written = []

    def write_then_stop(rows):
        store.write(rows)
        written.extend(rows)
        if len(written) >= 3:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_tasks(tasks, cluster, on_rows=write_then_stop, collect=False)
    store = ResultStore(tmp_path / "r.parquet", resume=True)
    done = store.done_keys()
    assert done == {r["key"] for r in written}
    run_tasks([t for t in tasks if t["key"] not in done], cluster, on_rows=store.write, collect=False)
    assert store.finish() == 8
    assert sorted(pq.read_table(tmp_path / "r.parquet").column("key").to_pylist()) == sorted(t["key"] for t in tasks)


def test_sweep_command_on_a_running_scheduler(tmp_path, cluster, capsys):
    path = sweep_file(tmp_path, "seed = {count = 2}\nresolution = 4.0")
    address = cluster.client.scheduler.address
    assert main(["sweep", str(path), "--out", str(tmp_path / "r.parquet"), "--scheduler", address]) == 0
    assert pq.read_table(tmp_path / "r.parquet").num_rows == 2
    assert "wrote" in capsys.readouterr().out


def test_stats_on_the_cluster_match_this_process(cluster):
    from uwcover.pipeline import load

    scene = load(SCENES / "paper-open.toml")
    assert studies.seed_stats(scene, 3, "random", where=cluster) == studies.seed_stats(scene, 3, "random")


def test_no_scheduler_answering_exits_2(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(execute, "CONNECT_TIMEOUT_S", 0.5)
    path = sweep_file(tmp_path, "seed = 1\nresolution = 4.0")
    assert main(["sweep", str(path), "--out", str(tmp_path / "r.parquet"), "--scheduler", "tcp://127.0.0.1:9"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("uwcover: tcp://127.0.0.1:9: no Dask scheduler answered"), err


# -- the estimate's planned placement on the cluster ----------------------------------------

def _tiny_scene(tmp_path: Path) -> Path:
    from tests.scene_files import tiny_doc, write

    return write(tmp_path, tiny_doc(), "tiny.toml")


def test_the_planned_placement_is_a_task_of_the_cluster(tmp_path, cluster):
    """limits_task on a worker gives the limits this process computes, and its progress
    lines come back through the scheduler."""
    from uwcover.analysis.estimate import open_scene
    from uwcover.analysis.limits import limits
    from uwcover.pipeline import load

    case = open_scene(load(_tiny_scene(tmp_path)))
    job = cluster.submit(studies.limits_task, case, 4.0, False, label="plan")
    got = job.result()
    here = limits(case, resolution=4.0, fit=False)
    assert got.to_json() == here.to_json() and got.planned.passed
    assert got.planned.placement.deployment.to_json() == here.planned.placement.deployment.to_json()
    assert isinstance(job.status(), str) and job.status()   # its last progress line


def test_estimate_on_the_cluster_plans_there_and_keeps_the_plan(tmp_path, cluster, monkeypatch, capsys):
    """`uwcover estimate --scheduler`: the plan is made by a worker (this process's planner
    is never called), stored in the disk cache, and read back by the next estimate, here in
    this process: the same figures, the entry not made again."""
    import json

    import uwcover.analysis.limits as limits_mod
    from uwcover import cache

    scene = _tiny_scene(tmp_path)
    entries = cache.folder() / "planned"
    before = set(entries.glob("*.json")) if entries.is_dir() else set()
    real_plan = limits_mod.plan

    def made_here() -> set:
        """The new entries of this scene's plans: the other xdist worker's tests plan into
        the run's cache too, at any moment (a plan of theirs once landed between the two
        estimates here)."""
        def of_this_scene(entry) -> bool:
            try:
                return json.loads(entry.read_text())["deployment"]["scene"] == str(scene)
            except (OSError, ValueError, KeyError, TypeError):
                return False
        return {e for e in set(entries.glob("*.json")) - before if of_this_scene(e)}

    def not_here(*a, **kw):
        raise AssertionError("planned on the client")

    monkeypatch.setattr(limits_mod, "plan", not_here)
    address = cluster.client.scheduler.address
    assert main(["estimate", str(scene), "--seeds", "3", "--no-fit", "--scheduler", address,
                 "--json", str(tmp_path / "a.json")]) == 0
    (entry,) = made_here()
    stamp = entry.stat().st_mtime_ns
    monkeypatch.setattr(limits_mod, "plan", real_plan)
    assert main(["estimate", str(scene), "--seeds", "3", "--no-fit", "--workers", "0",
                 "--json", str(tmp_path / "b.json")]) == 0
    a, b = (json.loads((tmp_path / n).read_text()) for n in ("a.json", "b.json"))
    assert a == b and a["obstacles_removed"]["planned"]["verdict"] == "pass"
    assert made_here() == {entry} and entry.stat().st_mtime_ns == stamp
    assert "planned placement (full map)" in capsys.readouterr().out
