"""The command line: outputs on disk, exit codes, one-line errors without tracebacks."""
from __future__ import annotations

import contextlib
import io
import json
import subprocess
import sys

import pytest

from tests.conftest import ROOT
from uwcover import pipeline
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
def test_bad_scene_exits_2_with_one_line_naming_file_and_key(tmp_path, capsys, text, key):
    # The first case through a subprocess (the process's own exit status and stderr), the
    # others through main() in this process, the function `python -m uwcover` calls: the same
    # guard maps each InputError to 2 and one line, and a fresh interpreter cost about 2 s a
    # case on a busy machine.
    bad = _write(tmp_path, text)
    if text == "name = [":
        res = _cli("run", bad, "--out", tmp_path / "out")
        code, err = res.returncode, res.stderr
    else:
        code, err = main(["run", str(bad), "--out", str(tmp_path / "out")]), capsys.readouterr().err
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err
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
def test_bad_flags_exit_2(tmp_path, capsys, flags, word):
    # In this process: main() is what `python -m uwcover` calls (sys.exit(main())), and the
    # same guard maps the flag's InputError to 2 and one line on stderr, with or without
    # ``last`` (which only arms signals and stdout for the process). Each flag used to cost a
    # fresh interpreter importing the engine (about 2 s); the process's own exit status is
    # still held once, for the first flag, and by the bad-scene cases above.
    args = ["run", PAPER, "--out", tmp_path, "--no-record", "--no-plot", "--no-verify", *flags]
    assert main([str(a) for a in args]) == 2
    err = capsys.readouterr().err
    assert word in err and "Traceback" not in err
    if flags == ["--break", "99"]:
        res = _cli(*args)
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
    its folder. Made once for the three tests below that read this run; two of them made the
    same run itself before (one of them with --no-record --no-plot, which change neither the
    deployment, the verdict, the exit status nor the summary's "run" line), the third its own
    --literal run at 4 m for a failing verdict to plot."""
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
    alone leaves, and says so (the --literal run at 2 m: :func:`literal_run`).

    The default run at 4 m, not 2 m: nearly all its time is the line-of-sight repair, and at
    2 m that took two rounds (7 robots, then 1) where 4 m takes one (measured: the first
    verdict fails on line-of-sight holes, one round sends 6 robots, the second passes).
    Either way the run must fail first, repair, and pass once."""
    assert main(["run", str(PAPER), "--out", str(tmp_path / "a"), "--resolution", "4",
                 "--no-record", "--no-plot"]) == 0
    out = capsys.readouterr().out
    assert "run               deploy, verify and repair" in out and out.count("verify: PASS") == 1
    assert "FAIL (los_coverage)" in out and "after 1 repair round:" in out
    status, out, _ = literal_run
    assert status == 1
    assert "run               literal Algorithm 1: stopped because not repaired" in out


def test_quiet_run_prints_nothing_and_its_status_is_the_verdict(tmp_path, capsys):
    # A run that deploys, verifies, repairs and verifies again, as the paper scene's default
    # run does (every line of it goes through the one echo that -q silences), but in about a
    # second, not 15 s of line-of-sight repair: paper-open, seed 1, without wall probes. Its
    # known answer, derived here by the library (tests/test_pipeline.py shows the same at
    # 2 m): the first verdict fails on a geometric hole, one repair round sends one robot,
    # the second verdict passes; so the quiet run's status is 0 and its deployment holds that
    # robot.
    scene = tmp_path / "open-no-probes.toml"
    text = (ROOT / "scenes" / "paper-open.toml").read_text()
    assert text.count("[sensing]\nscheme = \"rotation\"\nsteps = 36\n") == 1 and "wall_probes" not in text
    scene.write_text(text.replace("steps = 36\n", "steps = 36\nwall_probes = false\n", 1))
    lib = pipeline.deploy(pipeline.load(scene), resolution=4.0, coarse=True)
    assert [(r.line_of_sight, r.robots_sent) for r in lib.rounds] == [(False, 1)] and lib.passed
    capsys.readouterr()
    out_dir = tmp_path / "out"
    assert main(["run", str(scene), "--out", str(out_dir), "--resolution", "4", "--coarse", "-q",
                 "--no-record", "--no-plot"]) == 0
    out, err = capsys.readouterr()
    assert out == "" and err == ""
    dep = json.loads((out_dir / "deployment.json").read_text())
    verdict = json.loads((out_dir / "verdict.json").read_text())
    assert verdict["passed"] is True and verdict["inputs"]["coarse"] is True
    placed = sum(r.status == "placed" for r in lib.deployment.robots)
    assert sum(r["status"] == "placed" for r in dep["robots"]) == placed


def test_version_on_both_commands_and_plot_takes_a_verdict(tmp_path, capsys, literal_run):
    # In this process, through main(), as `python -m uwcover` calls it: the process's own
    # --version (both commands, tests/test_exit_codes.py) and plot's exit status 2
    # (tests/test_limits_work.py) stay held through subprocesses there. Four interpreters
    # importing the engine cost about 10 s here.
    for args in (["--version"], ["verify", "--version"]):
        assert main(args) == 0
        assert capsys.readouterr().out.startswith("uwcover")
    # A failing verdict to draw: the --literal run of :func:`literal_run` (exit status 1, its
    # line-of-sight holes asserted above), read only. This test made its own --literal run
    # at 4 m --coarse before, for the same two files of the same kind.
    status, _, out = literal_run
    assert status == 1 and not json.loads((out / "verdict.json").read_text())["passed"]
    args = ["plot", out / "deployment.json", "-o", tmp_path / "f.png", "--verdict", out / "verdict.json"]
    assert main([str(a) for a in args]) == 0 and (tmp_path / "f.png").read_bytes()[:4] == b"\x89PNG"
    capsys.readouterr()
    args = ["plot", out / "deployment.json", "-o", tmp_path / "g.png", "--verdict", out / "deployment.json"]
    assert main([str(a) for a in args]) == 2
    err = capsys.readouterr().err
    assert "not a verdict file" in err and "Traceback" not in err and not (tmp_path / "g.png").exists()


def test_a_negative_worker_count_is_refused_before_any_output_exists(tmp_path, capsys):
    out = tmp_path / "never"
    assert main(["run", str(PAPER), "--out", str(out), "--workers", "-1"]) == 2
    assert capsys.readouterr().err.strip() == "uwcover: --workers: must be >= 0, got -1"
    assert not out.exists()
