"""The command line: outputs on disk, exit codes, one-line errors without tracebacks."""
from __future__ import annotations

import contextlib
import io
import json
import subprocess
import sys

import pytest

from tests.conftest import ROOT
from uwcover.cli import main

PAPER = ROOT / "scenes" / "paper.toml"


def _cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "uwcover", *map(str, args)], capture_output=True,
                          text=True, cwd=cwd or ROOT, timeout=300)


def test_run_writes_the_deployment_and_prints_the_summary(tmp_path, capsys):
    assert main(["run", str(PAPER), "--out", str(tmp_path), "--no-verify", "--no-record", "--no-plot"]) == 0
    out = capsys.readouterr().out
    dep = json.loads((tmp_path / "deployment.json").read_text())
    dropped = sum(s["dropped"] for s in dep["ships"])
    assert f"robots dropped    {dropped} of 50" in out
    assert f"mission time      {dep['mission_time_s']:.0f} s" in out
    assert f"pings             {dep['pings']['total']}" in out
    assert not dep["scene"].startswith("/")  # relative to the file, so the run folder can move
    assert (tmp_path / dep["scene"]).resolve() == PAPER.resolve()


def test_flags_override_scene_keys(tmp_path):
    assert main(["run", str(PAPER), "--out", str(tmp_path), "--seed", "7", "--policy", "random",
                 "--margin", "4", "--no-verify", "--no-record", "--no-plot"]) == 0
    dep = json.loads((tmp_path / "deployment.json").read_text())
    assert (dep["seed"], dep["policy"], dep["margin"]) == (7, "random", 4.0)


def _write(tmp_path, text):
    p = tmp_path / "bad.toml"
    p.write_text(text)
    return p


GOOD = PAPER.read_text()


@pytest.mark.parametrize("text, key", [
    ("name = [", ""),
    ("bogus = 1\n" + GOOD, "bogus"),
    (GOOD + "\nbogus = 1\n", "policy.bogus"),
    (GOOD.replace("robots = 25\nmanifest = \"paper\"", "robots = 0", 1), "ships[0].robots"),
    (GOOD.replace("position = [30.0, 30.0, 0.0]", "position = [30.0, 30.0, -5.0]"), "ships[0].position"),
    (GOOD.replace("radius = 30.0", "radius = -30.0"), "obstacles[0].radius"),
    (GOOD.replace("radius = 30.0", "radius = nan"), "obstacles[0].radius"),
    (GOOD.replace("dt = 1.0", "dt = \"one\""), "dt"),
])
def test_bad_scene_exits_2_with_one_line_naming_file_and_key(tmp_path, text, key):
    bad = _write(tmp_path, text)
    res = _cli("run", bad, "--out", tmp_path / "out")
    assert res.returncode == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in res.stderr
    assert lines[0].startswith(f"uwcover: {bad}: ")
    assert f": {key}: " in lines[0] or not key
    assert not (tmp_path / "out" / "deployment.json").exists()


@pytest.mark.parametrize("flags, word", [
    (["--break", "99"], "faults.break"),
    (["--seed", "-1"], "--seed"),
    (["--margin", "-1"], "--margin"),
    (["--margin", "50"], "smallest r_dc (50 m)"),
    (["--resolution", "0"], "--resolution"),
])
def test_bad_flags_exit_2(tmp_path, flags, word):
    res = _cli("run", PAPER, "--out", tmp_path, "--no-record", "--no-plot", "--no-verify", *flags)
    assert res.returncode == 2 and word in res.stderr and "Traceback" not in res.stderr


def test_missing_scene_and_unknown_policy_exit_2(tmp_path):
    res = _cli("run", tmp_path / "nope.toml")
    assert res.returncode == 2 and "cannot read scene file" in res.stderr
    res = _cli("run", PAPER, "--policy", "greedy")
    assert res.returncode == 2 and "invalid choice" in res.stderr


def test_estimate_prints_the_robot_count_table(capsys):
    assert main(["estimate", str(ROOT / "scenes" / "paper-open.toml"), "--seeds", "2", "--no-plan"]) == 0
    out = capsys.readouterr().out.splitlines()
    row = out[-1].split()
    assert row[0] == "first" and row[1] == "2"
    assert 20 <= float(row[2]) <= 40  # the paper reports 32; ours is 27 for seeds 1-2


@pytest.fixture(scope="module")
def literal_run(tmp_path_factory):
    """``uwcover run`` of the paper scene at 2 m with --literal (the paper's Algorithm 1 alone,
    no repair), with its recording and figure: its exit status, what it printed on stdout and
    its folder. Made once for the two tests below that read this run; each made the same run
    itself before (one of them with --no-record --no-plot, which change neither the
    deployment, the verdict, the exit status nor the summary's "run" line)."""
    out = tmp_path_factory.mktemp("literal")
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        status = main(["run", str(PAPER), "--out", str(out), "--resolution", "2", "--literal"])
    return status, printed.getvalue(), out


def test_run_end_to_end_writes_all_four_outputs_with_the_verdict_in_the_recording(literal_run):
    from tests.rrd import chunks_by_entity

    # --literal: the paper's Algorithm 1 alone leaves line-of-sight holes for the recording.
    status, _, tmp_path = literal_run
    verdict = json.loads((tmp_path / "verdict.json").read_text())
    assert status == 1 and not verdict["passed"]
    png = (tmp_path / "figure.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    entities = chunks_by_entity(tmp_path / "recording.rrd")
    assert "world/verify/summary" in entities  # the verifier writes into the same recording
    holes = verdict["checks"]["los_coverage"]["where"]
    assert holes and any(e.startswith("world/verify/los_holes/") for e in entities)


def test_run_by_default_repairs_until_verified(tmp_path, capsys, literal_run):
    """The bundled paper scene passes with default flags; --literal reports what Algorithm 1
    alone leaves, and says so (the --literal run at 2 m: :func:`literal_run`)."""
    assert main(["run", str(PAPER), "--out", str(tmp_path / "a"), "--resolution", "2",
                 "--no-record", "--no-plot"]) == 0
    out = capsys.readouterr().out
    assert "run               deploy, verify and repair" in out and out.count("verify: PASS") == 1
    status, out, _ = literal_run
    assert status == 1
    assert "run               literal Algorithm 1: stopped because not repaired" in out


def test_quiet_run_prints_nothing_and_its_status_is_the_verdict(tmp_path, capsys):
    assert main(["run", str(PAPER), "--out", str(tmp_path), "--resolution", "4", "--coarse", "-q",
                 "--no-record", "--no-plot"]) in (0, 1)
    out, err = capsys.readouterr()
    assert out == "" and err == ""
    assert (tmp_path / "deployment.json").exists() and (tmp_path / "verdict.json").exists()


def test_version_on_both_commands_and_plot_takes_a_verdict(tmp_path):
    for args in (["--version"], ["verify", "--version"]):
        res = _cli(*args)
        assert res.returncode == 0 and res.stdout.startswith("uwcover")
    out = tmp_path / "run"
    assert main(["run", str(PAPER), "--out", str(out), "--resolution", "4", "--coarse", "--literal",
                 "--no-record", "--no-plot"]) == 1
    res = _cli("plot", out / "deployment.json", "-o", tmp_path / "f.png", "--verdict", out / "verdict.json")
    assert res.returncode == 0 and (tmp_path / "f.png").read_bytes()[:4] == b"\x89PNG"
    res = _cli("plot", out / "deployment.json", "-o", tmp_path / "g.png", "--verdict", out / "deployment.json")
    assert res.returncode == 2 and "not a verdict file" in res.stderr and not (tmp_path / "g.png").exists()


def test_a_negative_worker_count_is_refused_before_any_output_exists(tmp_path, capsys):
    out = tmp_path / "never"
    assert main(["run", str(PAPER), "--out", str(out), "--workers", "-1"]) == 2
    assert capsys.readouterr().err.strip() == "uwcover: --workers: must be >= 0, got -1"
    assert not out.exists()
