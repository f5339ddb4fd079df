"""Signals and a closed stdout, through subprocesses: SIGTERM is handled like Ctrl-C (cleanup,
exit 143), Ctrl-C during Open3D's first import is 130 (not pybind11's "initialization
failed", exit 3), a missing Open3D is exit 2 naming the extra, a reader that leaves the pipe
(``| head -1``) ends the command quietly with 141, usage errors are one line, ``--out ''`` is
refused, a sweep interrupted on a cluster prints no traceback from any process, a sweep onto
a full disk is 2, and a run interrupted while its recorder starts ends at once."""
from __future__ import annotations

import glob
import os
import select
import signal
import subprocess
import sys
import tempfile
import time
import textwrap
from pathlib import Path

import pytest

from tests.processes import spawned
from tests.scene_files import tiny_doc, to_toml

ROOT = Path(__file__).resolve().parents[1]
ENV = dict(os.environ, MPLBACKEND="Agg", PYTHONPATH=str(ROOT), PYTHONUNBUFFERED="1")
SPHERE = [{"type": "sphere", "center": [30.0, 30.0, 40.0], "radius": 5.0}]


def command(*args, prelude: str = "") -> list[str]:
    code = f"import sys\n{prelude}\nfrom uwcover.cli import main\nsys.exit(main())"
    return [sys.executable, "-c", code, *map(str, args)]


def run(*args, prelude: str = "", timeout: float = 60) -> subprocess.CompletedProcess:
    return subprocess.run(command(*args, prelude=prelude), capture_output=True, text=True,
                          timeout=timeout, env=ENV, cwd=ROOT)


@pytest.fixture(scope="module")
def scenes(tmp_path_factory) -> dict[str, Path]:
    folder = tmp_path_factory.mktemp("scenes")
    out = {}
    for name, doc in (("tiny", tiny_doc()), ("sphere", tiny_doc(name="sphere", obstacles=SPHERE))):
        out[name] = folder / f"{name}.toml"
        out[name].write_text(to_toml(doc))
    return out


def tracebacks() -> set[str]:
    return set(glob.glob(os.path.join(tempfile.gettempdir(), "uwcover-traceback-*")))


def test_sigterm_during_a_run_cleans_up_and_exits_143(tmp_path):
    with spawned([sys.executable, "-m", "uwcover", "run", str(ROOT / "scenes" / "paper.toml"),
                  "--out", str(tmp_path / "o")], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                 text=True, env=ENV, cwd=ROOT) as proc:
        ready, _, _ = select.select([proc.stdout], [], [], 120)
        assert ready and proc.stdout.readline(), "the run printed nothing within 120 s"
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=60)
    assert "Traceback" not in err, err
    assert proc.returncode == 143, err[-500:]
    assert err.strip().splitlines()[-1] == "uwcover: terminated"
    assert not list((tmp_path / "o").glob(".staging-*"))
    assert not (tmp_path / "o" / "deployment.json").exists()  # nothing half-published


# Stands for Open3D's extension: its initialisation turns an interrupt into an ImportError,
# as pybind11 does. The interrupt arrives while it initialises.
FAKE_OPEN3D = """
import os, signal, time
os.kill(os.getpid(), signal.SIGINT)
try:
    time.sleep(0.5)
except KeyboardInterrupt:
    raise ImportError("initialization failed")
"""


def test_ctrl_c_during_open3ds_first_import_is_130(scenes, tmp_path):
    (tmp_path / "fake" / "open3d").mkdir(parents=True)
    (tmp_path / "fake" / "open3d" / "__init__.py").write_text(FAKE_OPEN3D)
    before = tracebacks()
    res = run("run", scenes["sphere"], "--out", tmp_path / "o", "--resolution", "4", "--no-plot",
              prelude=f"sys.path.insert(0, {str(tmp_path / 'fake')!r})")
    assert res.returncode == 130, res.stderr
    assert "Traceback" not in res.stderr and "initialization failed" not in res.stderr
    assert res.stderr.strip().splitlines()[-1] == "uwcover: interrupted"
    assert tracebacks() == before


def test_a_missing_open3d_is_2_naming_the_extra(scenes, tmp_path):
    res = run("run", scenes["sphere"], "--out", tmp_path / "o", "--resolution", "4", "--no-plot",
              prelude="sys.modules['open3d'] = None")
    assert res.returncode == 2, res.stderr
    line = res.stderr.strip()
    assert line.startswith("uwcover: Open3D is not installed") and len(line.splitlines()) == 1
    assert 'pip install "uwcover[cpu]"' in line


def closed_stdout(args) -> subprocess.Popen:
    """The command with its stdout a pipe whose reader has left before it writes."""
    read, write = os.pipe()
    os.close(read)
    try:
        return subprocess.run(args, stdout=write, stderr=subprocess.PIPE, text=True, timeout=60,
                              env=ENV, cwd=ROOT)
    finally:
        os.close(write)


def test_run_into_a_closed_pipe_still_publishes_and_ends_quietly_with_141(scenes, tmp_path):
    before = tracebacks()
    res = closed_stdout(command("run", scenes["tiny"], "--out", tmp_path / "o", "--resolution", "4",
                                "--no-plot", "--no-record"))
    assert (res.returncode, res.stderr) == (141, "")
    assert (tmp_path / "o" / "deployment.json").is_file()  # the work was not lost
    assert tracebacks() == before


@pytest.fixture(scope="module")
def tiny_deployment(scenes, tmp_path_factory) -> Path:
    """The tiny scene's run, for the verifier to read: made once, in this process (it is not
    what these tests are about; each case below made the same run in a subprocess before)."""
    from uwcover.cli import main

    out = tmp_path_factory.mktemp("tiny-run") / "o"
    assert main(["run", str(scenes["tiny"]), "--out", str(out), "--resolution", "4", "--no-plot",
                 "--no-record", "-q"]) == 0
    return out / "deployment.json"


@pytest.mark.parametrize("extra", [[], ["--json", "-"]])
def test_verify_into_a_closed_pipe_ends_quietly_with_141(tiny_deployment, extra):
    before = tracebacks()
    res = closed_stdout(command("verify", tiny_deployment, "--resolution", "4", *extra))
    assert res.returncode == 141, res.stderr
    # With --json -, the summary goes to stderr (stdout is the JSON's alone), and nothing else.
    assert res.stderr == "" if not extra else res.stderr.startswith("verify: PASS")
    assert "error" not in res.stderr and "Traceback" not in res.stderr
    assert tracebacks() == before  # no "internal error", no traceback file


@pytest.mark.parametrize("args, line", [
    (["run", "{tiny}", "--resolution", "x"],
     "uwcover run: error: argument --resolution: invalid float value: 'x' (try 'uwcover run --help')"),
    (["run", "{tiny}", "--out", ""],
     "uwcover run: error: argument --out: must not be empty: give a path (try 'uwcover run --help')"),
    (["run"], "uwcover run: error: the following arguments are required: scene (try 'uwcover run --help')"),
    (["frobnicate"], "uwcover: error: argument COMMAND: invalid choice: 'frobnicate' (choose from "),
    (["verify", "d.json", "--resolution", "x"],
     "uwcover verify: error: argument --resolution: not a number: 'x' (try 'uwcover verify --help')"),
    (["verify", "d.json", "--json", ""],
     "uwcover verify: error: argument --json: must not be empty: give a path (try 'uwcover verify --help')"),
    (["sweep", "s.toml", "--out", ""],
     "uwcover sweep: error: argument --out: must not be empty: give a path (try 'uwcover sweep --help')"),
])
def test_usage_errors_are_one_line_and_2(scenes, args, line, capsys):
    # The first error of each command through a subprocess (the process's own status and
    # stderr); the others through main() in this process, where the same parser prints them
    # and the same guard returns 2, without a fresh interpreter for each.
    argv = [a.format(tiny=scenes["tiny"]) for a in args]
    if args in (["run", "{tiny}", "--resolution", "x"], ["verify", "d.json", "--resolution", "x"],
                ["sweep", "s.toml", "--out", ""]):
        res = run(*argv)
        code, err = res.returncode, res.stderr
    else:
        from uwcover.cli import main

        code, err = main(argv), capsys.readouterr().err
    assert code == 2
    assert len(err.strip().splitlines()) == 1, err
    assert err.strip().startswith(line), err


def test_out_empty_writes_nothing_into_the_current_folder(scenes, tmp_path):
    res = subprocess.run(command("run", scenes["tiny"], "--out", ""), capture_output=True, text=True,
                         timeout=60, env=ENV, cwd=tmp_path)
    assert res.returncode == 2 and list(tmp_path.iterdir()) == []


SWEEP = 'scenes = ["paper-open.toml"]\n[axes]\nseed = {count = 40}\nresolution = 4.0\n'


@pytest.mark.parametrize("sig, code, word", [(signal.SIGINT, 130, "interrupted"),
                                             (signal.SIGTERM, 143, "terminated")])
def test_a_sweep_on_a_cluster_interrupted_prints_no_traceback_from_any_process(tmp_path, sig, code, word):
    (tmp_path / "paper-open.toml").write_bytes((ROOT / "scenes" / "paper-open.toml").read_bytes())
    (tmp_path / "s.sweep.toml").write_text(SWEEP)
    with spawned([sys.executable, "-m", "uwcover", "sweep", str(tmp_path / "s.sweep.toml"), "--out",
                  str(tmp_path / "r.parquet"), "--workers", "2"], stdout=subprocess.PIPE,
                 stderr=subprocess.PIPE, text=True, env=ENV, cwd=tmp_path) as proc:
        ready, _, _ = select.select([proc.stderr], [], [], 60)
        assert ready and proc.stderr.readline().startswith("sweep s: 40 tasks")
        time.sleep(1.5)  # the workers are up and running tasks
        os.killpg(proc.pid, sig)  # as a terminal's Ctrl-C: to every process of the group
        t0 = time.perf_counter()
        _, err = proc.communicate(timeout=60)
    assert "Traceback" not in err and "Exception ignored" not in err, err
    assert proc.returncode == code, err[-800:]
    assert err.strip().splitlines()[-1] == f"uwcover: {word}"
    assert time.perf_counter() - t0 < 10  # the workers' tasks are not waited for


def test_a_sweep_onto_a_full_disk_is_2(tmp_path):
    (tmp_path / "paper-open.toml").write_bytes((ROOT / "scenes" / "paper-open.toml").read_bytes())
    (tmp_path / "s.sweep.toml").write_text(SWEEP.replace("40", "2"))
    full = ("import errno, pyarrow.parquet as pq\n"
            "def full(*a, **k):\n    raise OSError(errno.ENOSPC, 'No space left on device')\n"
            "pq.write_table = full")
    res = run("sweep", tmp_path / "s.sweep.toml", "--out", tmp_path / "r.parquet", "--workers", "0",
              prelude=full)
    assert res.returncode == 2, res.stderr
    last = res.stderr.strip().splitlines()[-1]
    assert last.startswith(f"uwcover: {tmp_path / 'r.parquet.parts'}: cannot write: No space left on device")
    assert "Traceback" not in res.stderr


def test_ctrl_c_while_the_recorder_starts_ends_the_run_within_seconds(scenes, tmp_path):
    # The Recorder is built (its file sink holds the FIFO open) but never handed back: Ctrl-C
    # came as its constructor returned. The FIFO's reader used to wait 60 s for it to close.
    prelude = ("import uwcover.sinks.recording as rec\n"
               "built = rec.Recorder.__init__\n"
               "def interrupted(self, *a, **k):\n    built(self, *a, **k)\n    raise KeyboardInterrupt\n"
               "rec.Recorder.__init__ = interrupted")
    t0 = time.perf_counter()
    res = run("run", scenes["tiny"], "--out", tmp_path / "o", "--resolution", "4", "--no-plot",
              prelude=prelude, timeout=60)
    took = time.perf_counter() - t0
    assert res.returncode == 130, res.stderr
    assert res.stderr.strip().splitlines()[-1] == "uwcover: interrupted"
    assert took < 10, f"{took:.1f} s"
    assert not list((tmp_path / "o").glob(".staging-*"))


def test_a_ctrl_c_inside_a_gc_callback_is_raised_after_it_once():
    """The handler asks again from a timer: asked at once it re-entered itself inside the
    callback until a RecursionError was printed there (seen in a sweep under load)."""
    code = textwrap.dedent("""
        import gc, os, signal, sys, time
        from uwcover.errors import take_signals
        take_signals()
        def callback(phase, info):
            if phase == "start":
                os.kill(os.getpid(), signal.SIGINT)
                time.sleep(0.2)   # still inside the callback when the signal is handled
        gc.callbacks.append(callback)
        try:
            gc.collect()
            gc.callbacks.remove(callback)
            for _ in range(100):
                time.sleep(0.01)
        except KeyboardInterrupt:
            print("interrupted after the callback")
            sys.exit(0)
        print("lost")
    """)
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, env=ENV)
    assert res.stdout.strip() == "interrupted after the callback", res.stdout + res.stderr
    assert "Exception ignored" not in res.stderr and "RecursionError" not in res.stderr, res.stderr
