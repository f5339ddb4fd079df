"""The command line's recording drain (FIFO -> file) and the allocator options Rerun loads with."""
from __future__ import annotations

import errno
import json
import os
import subprocess
import sys
import threading
from pathlib import Path

import pytest

from uwcover.cli.run import Drain
from uwcover.files import OutputError

ROOT = Path(__file__).resolve().parent.parent


def _write_in_pieces(fifo: Path, pieces: list[bytes]) -> None:
    fd = os.open(fifo, os.O_WRONLY)  # blocks until the drain opens its end
    try:
        for piece in pieces:
            os.write(fd, piece)
    finally:
        os.close(fd)


def _drain(tmp_path: Path, pieces: list[bytes], pause: float) -> tuple[Drain, bytes]:
    target = tmp_path / "out.rrd"
    drain = Drain(tmp_path / "recording.fifo", target, target, pause=pause)
    writer = threading.Thread(target=_write_in_pieces, args=(drain.fifo, pieces))
    writer.start()
    writer.join()
    drain.close(wait=30.0)
    drain.raise_error()
    return drain, target.read_bytes()


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="FIFOs")
def test_the_drain_takes_many_writes_in_few_rounds(tmp_path):
    """300 writes of 1 KB (as Rerun writes about one a chunk) reach the file whole, in at
    most 3 rounds (the first write, then everything written during the pause, then the
    end), not one wake-up per write."""
    pieces = [bytes([k % 251]) * 1000 for k in range(300)]
    drain, got = _drain(tmp_path, pieces, pause=0.5)
    assert got == b"".join(pieces)
    if sys.platform.startswith("linux"):  # where the FIFO can be made DRAIN_PIPE big
        assert 1 <= drain.rounds <= 3
    assert not drain.fifo.exists()


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="FIFOs")
def test_closing_the_drain_cuts_its_pause_short(tmp_path):
    """A pause of 600 s: close() (the recorder is closed by then) wakes the drain, which
    takes the rest and ends; it does not sit out its pause after the last bytes."""
    pieces = [b"a" * 1000] * 20
    drain, got = _drain(tmp_path, pieces, pause=600.0)  # close(wait=30): raise_error if alive
    assert got == b"".join(pieces) and not drain._thread.is_alive()


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="FIFOs")
def test_the_drain_reads_and_writes_where_splice_is_refused(tmp_path, monkeypatch):
    """Where the kernel cannot splice between the FIFO and the target, the bytes are read
    and written instead: the same file."""
    calls = []

    def refuse(*args, **kwargs):
        calls.append(args)
        raise OSError(errno.EINVAL, "splice refused")

    monkeypatch.setattr(os, "splice", refuse, raising=False)
    pieces = [os.urandom(5000) for _ in range(50)]
    drain, got = _drain(tmp_path, pieces, pause=0.01)
    assert got == b"".join(pieces) and len(calls) == 1 and drain.rounds >= 1


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="FIFOs")
def test_the_drain_reports_a_full_device(tmp_path):
    """Writing to /dev/full fails; the drain still empties the FIFO (the writer never
    blocks) and the error names the file."""
    if not Path("/dev/full").exists():
        pytest.skip("no /dev/full")
    drain = Drain(tmp_path / "recording.fifo", Path("/dev/full"), Path("/dev/full"), pause=0.01)
    _write_in_pieces(drain.fifo, [b"x" * 100_000] * 30)  # 3 MB, more than the FIFO holds
    drain.close(wait=30.0)
    with pytest.raises(OutputError, match="cannot write the recording"):
        drain.raise_error()


_PROBE = """
import json, os, sys
import uwcover.sinks.recording as R
print(json.dumps([R.ALLOCATOR_SET, {k: os.environ.get(k) for k in R.ALLOCATOR_OPTIONS}]))
"""


def _probe(**env: str) -> tuple[dict, dict]:
    clean = {k: v for k, v in os.environ.items() if not k.startswith("MIMALLOC_")}
    out = subprocess.run([sys.executable, "-c", _PROBE], env={**clean, **env}, cwd=ROOT,
                         capture_output=True, text=True, check=True).stdout
    return tuple(json.loads(out))


def test_rerun_loads_with_the_allocator_options_and_the_environment_is_kept():
    """A process that imports the recorder first loads Rerun with the allocator options,
    then has them out of its environment again (a viewer it spawns inherits it as it was); an
    option the environment sets is left to it."""
    from uwcover.sinks.recording import ALLOCATOR_OPTIONS

    applied, env = _probe()
    assert applied == ALLOCATOR_OPTIONS and all(v is None for v in env.values())
    applied, env = _probe(MIMALLOC_PURGE_DELAY="5")
    assert applied == {k: v for k, v in ALLOCATOR_OPTIONS.items() if k != "MIMALLOC_PURGE_DELAY"}
    assert env["MIMALLOC_PURGE_DELAY"] == "5" and env["MIMALLOC_ARENA_EAGER_COMMIT"] is None


_PEAK = """
import sys
import uwcover.sinks.recording as R
from pathlib import Path
from tests.recording_cases import lattice_run

def hwm():
    with open("/proc/self/status") as f:
        return next(int(l.split()[1]) for l in f if l.startswith("VmHWM")) / 1024

scene, events = lattice_run(600, steps=8)
with open("/proc/self/clear_refs", "w") as f:
    f.write("5")
before = hwm()
with R.Recorder(scene, rrd=Path(sys.argv[1])) as rec:
    for e in events:
        rec(e)
print(hwm() - before)
"""


@pytest.mark.skipif(not Path("/proc/self/clear_refs").exists(), reason="Linux's peak resident set")
def test_the_allocator_options_lower_the_recorders_peak(tmp_path):
    """600 robots (601 entities of their own): the resident set's peak rises less, by 3 MB
    or more, with the allocator options than with mimalloc's defaults (measured: about 89
    against 96 MB)."""
    clean = {k: v for k, v in os.environ.items() if not k.startswith("MIMALLOC_")}
    rise = {}
    for label, extra in (("tuned", {}), ("default", {"MIMALLOC_PURGE_DELAY": "10",
                                                      "MIMALLOC_ARENA_EAGER_COMMIT": "2"})):
        out = subprocess.run([sys.executable, "-c", _PEAK, str(tmp_path / f"{label}.rrd")],
                             env={**clean, **extra}, cwd=ROOT, capture_output=True, text=True, check=True)
        rise[label] = float(out.stdout.split()[-1])
    assert rise["tuned"] <= rise["default"] - 3.0, rise
