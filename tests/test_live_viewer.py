"""uwcover/sinks/recording.py against a real Rerun viewer process: connect, spawn, refusals.

The viewer is the ``rerun`` installed with rerun-sdk, started headless as a gRPC server
(``rerun --serve-grpc --port P --save FILE``): it writes what it receives to FILE, which the
tests read back with Rerun's chunk reader. Every test that could hang runs under an alarm.
"""
from __future__ import annotations

import importlib.util
import os
import signal
import socket
import subprocess
import sys
import time
import warnings
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pytest
import rerun as rr

from tests.processes import end_group
from tests.recording_cases import F32, check_batches, hand_made_run
from tests.rrd import chunks_by_entity, rows, step_rows
from uwcover import events as ev
from uwcover.errors import InputError
from uwcover.sinks.recording import Recorder, grpc_address, moving_path


def _viewer_binary() -> Path:
    """The viewer executable of rerun-sdk itself, where its ``rerun`` script finds it. The script
    runs it as a child: killing the script would leave the server running (the viewer that
    "goes away" would not go, and would outlive the tests)."""
    spec = importlib.util.find_spec("rerun_cli")
    here = Path(spec.origin).parent if spec and spec.origin else Path("/nonexistent")
    for name in ("Rerun.app/Contents/MacOS/Rerun", "rerun.exe"):
        if (here / name).is_file():
            return here / name
    return here / "rerun"


RERUN = _viewer_binary()
needs_rerun = pytest.mark.skipif(not RERUN.exists(), reason="the rerun binary of rerun-sdk is not installed")


@contextmanager
def alarm(seconds: int):
    """Fail instead of hanging."""
    def fire(signum, frame):
        raise TimeoutError(f"still running after {seconds} s")

    old = signal.signal(signal.SIGALRM, fire)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def url(port: int) -> str:
    return f"rerun+http://127.0.0.1:{port}/proxy"


@contextmanager
def viewer(tmp_path: Path):
    """A headless Rerun gRPC server on a free port that saves what it receives:
    yields ``(port, saved_file, process)``."""
    port, saved = free_port(), tmp_path / "received.rrd"
    # Its own process group: whatever it starts is killed with it at the end.
    proc = subprocess.Popen([str(RERUN), "--serve-grpc", "--bind", "127.0.0.1", "--port", str(port),
                             "--save", str(saved)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            env={**os.environ, "RERUN_APP_ONLY": "true"}, start_new_session=True)
    try:
        deadline = time.monotonic() + 30
        while True:
            try:
                socket.create_connection(("127.0.0.1", port), timeout=0.5).close()
                break
            except OSError:
                if proc.poll() is not None or time.monotonic() > deadline:
                    raise RuntimeError("the rerun server did not start")
                time.sleep(0.1)
        yield port, saved, proc
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
            try:
                proc.wait(10)
            except subprocess.TimeoutExpired:
                pass
        end_group(proc)


def received(saved: Path, want: str, timeout: float = 20.0) -> dict[str, list]:
    """The chunks the server saved, once ``want`` (an entity) is among them."""
    deadline = time.monotonic() + timeout
    while True:
        if saved.exists() and saved.stat().st_size:
            try:
                with warnings.catch_warnings():
                    # A file still being written has no footer yet: Rerun warns, and reads it.
                    warnings.filterwarnings("ignore", message="RRD file has no footer")
                    ent = chunks_by_entity(saved)
                if want in ent:
                    return ent
            except (OSError, ValueError, RuntimeError):  # a half-written message at the end
                pass
        if time.monotonic() > deadline:
            raise AssertionError(f"the viewer received no {want!r} within {timeout} s")
        time.sleep(0.2)


# -- a real viewer ---------------------------------------------------------------------------

@needs_rerun
def test_connect_streams_to_a_real_viewer_and_saves_the_file(tmp_path):
    """File and viewer at once: the viewer receives what the file holds, row for row."""
    scene, events = hand_made_run()
    local = tmp_path / "local.rrd"
    with alarm(90), viewer(tmp_path) as (port, saved, _):
        with Recorder(scene, rrd=local, connect=url(port), recording_id="live-run", timeout=10) as rec:
            assert rec.live
            for e in events:
                rec(e)
            rec.stream.log("world/verify/summary", rr.TextLog("verdict: PASS"))
        got = received(saved, "world/verify/summary")
    mine = chunks_by_entity(local)
    assert [r.recording_id for r in rr.chunk.RrdReader(local).recordings()] == ["live-run"]
    assert check_batches(got, events) == check_batches(mine, events) > 15
    for robot in (1, 2, 4):
        steps = [e for e in events if isinstance(e, ev.Step) and e.robot == robot]
        assert step_rows(got[moving_path(robot)]) == len(steps)
        np.testing.assert_allclose([v[0] for _, v in rows(got[moving_path(robot)], "Points3D:positions")],
                                   [e.position for e in steps], atol=F32)
    for name, component in (("log", "TextLog:text"), ("metrics/coverage_estimate", "Scalars:scalars"),
                            ("world/verify/summary", "TextLog:text")):
        assert rows(got[name], component) == rows(mine[name], component), name
    assert rows(got["world/verify/summary"], "TextLog:text")[-1][1] == ["verdict: PASS"]


@needs_rerun
def test_a_viewer_that_goes_away_does_not_hang_close(tmp_path):
    """The server dies mid-run: close() returns in bounded time and the file is whole."""
    scene, events = hand_made_run()
    local = tmp_path / "local.rrd"
    with alarm(60), viewer(tmp_path) as (port, saved, proc):
        rec = Recorder(scene, rrd=local, connect=url(port), timeout=10, flush_timeout=1.0)
        half = len(events) // 2
        for e in events[:half]:
            rec(e)
        proc.kill()
        proc.wait()
        for e in events[half:]:
            rec(e)
        t0 = time.monotonic()
        rec.close()
        assert time.monotonic() - t0 < 20
    assert check_batches(chunks_by_entity(local), events) > 15


# -- refusals --------------------------------------------------------------------------------

def test_connect_to_a_closed_port_fails_within_the_timeout():
    scene, _ = hand_made_run()
    port = free_port()  # bound and released: nothing listens
    t0 = time.monotonic()
    with alarm(20), pytest.raises(InputError) as err:
        Recorder(scene, connect=url(port), timeout=1.0)
    took = time.monotonic() - t0
    assert 0.8 < took < 5
    assert str(err.value) == f"--connect: nothing answers at {url(port)} within 1 s " \
                             "(start a viewer there: rerun, or rerun --serve-grpc)"


def test_the_command_line_says_one_line_and_exits_2(tmp_path, capsys):
    port = free_port()
    scene = Path(__file__).resolve().parent.parent / "scenes" / "paper-open.toml"
    proc = subprocess.run([sys.executable, "-m", "uwcover", "run", str(scene), "--out", str(tmp_path / "out"),
                           "--connect", f"127.0.0.1:{port}", "--no-plot", "--no-verify"],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.strip().splitlines() == [
        f"uwcover: --connect: nothing answers at {url(port)} within 5 s "
        "(start a viewer there: rerun, or rerun --serve-grpc)"]
    # The same command's other refusal through main() in this process: the guard and its one
    # line are the process's, held just above; an interpreter fewer.
    from uwcover.cli import main

    assert main(["run", str(scene), "--out", str(tmp_path / "out"), "--connect", "http://nowhere",
                 "--no-plot", "--no-verify"]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err, err
    assert "not a Rerun gRPC address: 'http://nowhere'" in err


@pytest.mark.parametrize("addr", ["http://127.0.0.1:9876/proxy", "rerun+http://127.0.0.1:9876/", "rerun+http://:9876/proxy",
                                  "rerun+http://127.0.0.1:99999/proxy", "rerun+http://127.0.0.1:x/proxy",
                                  "localhost:0", "", "rerun+http://127.0.0.1:9876/proxy?a=1"])
def test_malformed_addresses_are_refused(addr):
    scene, _ = hand_made_run()
    with pytest.raises(InputError, match=r"^--connect: not a Rerun gRPC address: .*\(expected rerun\+http://HOST:PORT/proxy"):
        Recorder(scene, connect=addr, timeout=0.1)


def test_address_forms():
    assert grpc_address("rerun+http://10.0.0.2:9000/proxy") == ("rerun+http://10.0.0.2:9000/proxy", "10.0.0.2", 9000)
    assert grpc_address("rerun://viewer.local/proxy") == ("rerun://viewer.local:9876/proxy", "viewer.local", 9876)
    assert grpc_address("rerun+https://h/proxy")[2] == 443
    assert grpc_address("host:1234") == ("rerun+http://host:1234/proxy", "host", 1234)
    assert grpc_address("9877") == ("rerun+http://127.0.0.1:9877/proxy", "127.0.0.1", 9877)
    assert grpc_address("rerun+http://[::1]:9876/proxy") == ("rerun+http://[::1]:9876/proxy", "::1", 9876)


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the display check is Linux's")
def test_spawn_without_a_display_is_refused_at_once(monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    scene, _ = hand_made_run()
    t0 = time.monotonic()
    with alarm(10), pytest.raises(InputError, match="^--spawn: no display for a viewer"):
        Recorder(scene, spawn=True)
    assert time.monotonic() - t0 < 1


@needs_rerun
@pytest.mark.skipif(bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")),
                    reason="a display is there: a viewer window would open")
def test_spawn_on_a_dead_display_does_not_hang(monkeypatch, tmp_path):
    """A viewer really spawned, on a display that is not there: it dies, and the recorder
    says so within its timeout (after Rerun's own wait for the viewer, about 5 s)."""
    monkeypatch.setenv("DISPLAY", ":987")  # no X server on :987
    scene, _ = hand_made_run()
    port = free_port()
    t0 = time.monotonic()
    with alarm(60), pytest.raises(InputError, match=f"^--spawn: the spawned viewer does not answer at "
                                                    f"127.0.0.1:{port} within 2 s"):
        Recorder(scene, rrd=tmp_path / "x.rrd", spawn=True, spawn_port=port, timeout=2.0)
    assert time.monotonic() - t0 < 30
