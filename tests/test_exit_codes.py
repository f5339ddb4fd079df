"""Exit status of every command, through a subprocess: 0 pass, 1 a check failed, 2 bad input
or an output that cannot be written, 3 an internal error (one line, the traceback saved to a
file), 130 Ctrl-C; never a bare traceback."""
from __future__ import annotations

import os
import re
import select
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.processes import spawned
from tests.scene_files import tiny_doc, to_toml

ROOT = Path(__file__).resolve().parents[1]
TINY = to_toml(tiny_doc())
ENV = dict(os.environ, MPLBACKEND="Agg", PYTHONPATH=str(ROOT))


def uwcover(*args, prelude: str = "", timeout: float = 120) -> subprocess.CompletedProcess:
    code = f"import sys\n{prelude}\nfrom uwcover.cli import main\nsys.exit(main())"
    return subprocess.run([sys.executable, "-c", code, *map(str, args)], capture_output=True,
                          text=True, timeout=timeout, env=ENV, cwd=ROOT)


@pytest.fixture(scope="module")
def tiny(tmp_path_factory) -> Path:
    p = tmp_path_factory.mktemp("scene") / "tiny.toml"
    p.write_text(TINY)
    return p


def no_traceback(res) -> None:
    assert "Traceback" not in res.stderr and "Traceback" not in res.stdout


def test_pass_is_0_and_fail_is_1(tiny, tmp_path):
    ok = uwcover("run", tiny, "--out", tmp_path / "a", "--resolution", "4", "--no-plot", "--no-record")
    assert ok.returncode == 0, ok.stderr
    csv = tmp_path / "one.csv"
    csv.write_text("x,y,z,r_dc\n30,30,0,50\n")  # one robot: holes in the far corners
    failed = uwcover("verify", csv, "--scene", tiny, "--resolution", "4", "--no-los")
    no_traceback(failed)
    assert failed.returncode == 1, failed.stdout[-400:]


@pytest.mark.parametrize("args", [
    ["run", "{tiny}", "--resolution", "0.001", "--out", "{tmp}/o"],
    ["run", "{tiny}", "--rrd", "/dev/full", "--out", "{tmp}/o", "--no-plot", "--resolution", "4"],
])
def test_bad_input_and_unwritable_outputs_are_2_with_one_line(tiny, tmp_path, args):
    res = uwcover(*[a.format(tiny=tiny, tmp=tmp_path) for a in args])
    no_traceback(res)
    assert res.returncode == 2, res.stderr
    assert len(res.stderr.strip().splitlines()) == 1 and res.stderr.startswith("uwcover: ")


def test_a_bug_is_3_with_one_line_and_the_traceback_in_a_file(tiny, tmp_path):
    prelude = ("import uwcover.pipeline\n"
               "def bug(*a, **k):\n    raise ZeroDivisionError('planted bug')\n"
               "uwcover.pipeline.load = bug")
    res = uwcover("run", tiny, "--out", tmp_path / "o", prelude=prelude)
    no_traceback(res)
    assert res.returncode == 3
    line = res.stderr.strip()
    m = re.fullmatch(r"uwcover: internal error: ZeroDivisionError: planted bug \(traceback in (\S+)\)", line)
    assert m, line
    saved = Path(m.group(1)).read_text()
    assert "Traceback" in saved and "planted bug" in saved
    Path(m.group(1)).unlink()


def test_ctrl_c_is_130_without_a_traceback(tiny, tmp_path):
    # A run long enough to interrupt: a bigger scene at 1 m voxels.
    with spawned([sys.executable, "-m", "uwcover", "run", str(ROOT / "scenes" / "paper.toml"),
                  "--out", str(tmp_path / "o")], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                 text=True, env={**ENV, "PYTHONUNBUFFERED": "1"}, cwd=ROOT) as proc:
        # Interrupt once the engine has printed its summary, while the run verifies. A fixed
        # delay lands wherever a busy machine (parallel tests) has got to: in Python's start
        # (killed by SIGINT, no 130), in Open3D's import ("ImportError: initialization
        # failed", exit 3), or while the recorder starts (a 60 s hang).
        ready, _, _ = select.select([proc.stdout], [], [], 120)
        assert ready and proc.stdout.readline(), "the run printed nothing within 120 s"
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=60)
    assert "Traceback" not in err
    assert proc.returncode == 130, err[-500:]
    assert err.strip().endswith("interrupted")
    assert not list((tmp_path / "o").glob(".staging-*"))  # nothing half-written is left


# A thread the interpreter waits for as it closes, as a recording's or a pool's would be: it
# says when the main thread has finished (the command's work is done), then keeps the process
# closing long enough for a Ctrl-C to land there.
LINGER = """
import threading, time
def _linger():
    while threading.main_thread().is_alive():
        time.sleep(0.01)
    sys.stderr.write("closing\\n"); sys.stderr.flush()
    time.sleep(30)
threading.Thread(target=_linger).start()
"""


@pytest.mark.parametrize("command", [["--version"], ["verify", "--version"], ["scenes"]])
def test_ctrl_c_while_the_process_closes_ends_it_at_once_without_a_traceback(command):
    code = f"import sys\n{LINGER}\nfrom uwcover.cli import main\nsys.exit(main())"
    with spawned([sys.executable, "-c", code, *command], stdout=subprocess.PIPE,
                 stderr=subprocess.PIPE, text=True, env=ENV, cwd=ROOT) as proc:
        assert proc.stderr.readline() == "closing\n"
        t0 = time.perf_counter()
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=20)
    assert "Traceback" not in err, err
    assert proc.returncode == 130
    assert time.perf_counter() - t0 < 5.0  # not after the lingering thread's 30 s
    assert out.strip()  # what the command printed before it closed still reaches the reader


LINGER_AND_TAKE_IT = LINGER.replace('sys.stderr.write("closing\\n"); sys.stderr.flush()',
                                    'import signal; signal.pthread_kill(threading.get_ident(), signal.SIGINT)')


def test_ctrl_c_that_the_kernel_hands_to_another_thread_while_the_process_closes_ends_it_too():
    # A process-wide signal goes to any thread that does not block it. Here it lands, for
    # sure, in the thread the closing interpreter waits to join; the main thread, where
    # Python runs signal handlers, would notice only once that thread ends (30 s here).
    assert "pthread_kill" in LINGER_AND_TAKE_IT
    code = f"import sys\n{LINGER_AND_TAKE_IT}\nfrom uwcover.cli import main\nsys.exit(main())"
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-c", code, "--version"], capture_output=True, text=True,
                          env=ENV, cwd=ROOT, timeout=25)
    assert "Traceback" not in proc.stderr, proc.stderr
    assert proc.returncode == 130
    assert time.perf_counter() - t0 < 10.0
    assert proc.stdout.startswith("uwcover ")
