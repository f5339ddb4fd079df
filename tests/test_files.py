"""uwcover.files: atomic writes, special targets written directly, outputs that are inputs
refused, write errors as exit-2 errors, and runs published together under a lock."""
from __future__ import annotations

import os
import stat
from pathlib import Path

import pytest

from uwcover import files
from uwcover.files import RUN_OUTPUTS, OutputError, Publication


def test_regular_file_is_replaced_whole_with_the_usual_mode(tmp_path):
    p = tmp_path / "a.json"
    p.write_text("old")
    files.write_text(p, "new\n")
    assert p.read_text() == "new\n"
    umask = os.umask(0)
    os.umask(umask)
    assert stat.S_IMODE(p.stat().st_mode) == 0o666 & ~umask
    assert [q.name for q in tmp_path.iterdir()] == ["a.json"]  # no temp file left


def test_a_symlink_to_a_file_keeps_the_link_and_replaces_its_target(tmp_path):
    target = tmp_path / "real.json"
    target.write_text("old")
    link = tmp_path / "link.json"
    link.symlink_to(target)
    files.write_text(link, "new")
    assert link.is_symlink() and target.read_text() == "new"


def test_devices_stay_devices(tmp_path):
    files.write_text("/dev/null", "x")
    assert Path("/dev/null").is_char_device()
    with pytest.raises(OutputError, match="/dev/full: cannot write: No space left"):
        files.write_text("/dev/full", "x" * 100_000)
    assert Path("/dev/full").is_char_device()


def test_a_fifo_is_written_directly(tmp_path):
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    r = os.open(fifo, os.O_RDONLY | os.O_NONBLOCK)
    try:
        files.write_text(fifo, "through the pipe")
        assert os.read(r, 100) == b"through the pipe"
    finally:
        os.close(r)
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode)


def test_dash_is_stdout(capfd):
    files.write_text("-", "to stdout\n")
    assert capfd.readouterr().out == "to stdout\n"


@pytest.mark.parametrize("make, problem", [
    (lambda d: d, "is a directory"),
    (lambda d: (d / "f").write_text("x") and d / "f" / "out.json", "is not a directory"),
])
def test_impossible_targets_are_refused_naming_the_path(tmp_path, make, problem):
    target = make(tmp_path)
    with pytest.raises(OutputError, match=problem) as err:
        files.write_text(target, "x")
    assert str(target) in str(err.value)


def test_an_output_that_is_an_input_is_refused(tmp_path):
    dep = tmp_path / "d.json"
    dep.write_text("{}")
    with pytest.raises(OutputError, match="is an input"):
        files.refuse_inputs(tmp_path / "." / "d.json", [dep], "--json")
    files.refuse_inputs(tmp_path / "other.json", [dep])
    files.refuse_inputs("/dev/null", ["/dev/null"])  # a device is no file to protect


def test_write_with_renames_a_produced_file_and_copies_to_a_device(tmp_path):
    out = tmp_path / "f.png"
    files.write_with(out, lambda p: p.write_bytes(b"png"))
    assert out.read_bytes() == b"png"
    files.write_with("/dev/null", lambda p: p.write_bytes(b"png"))
    with pytest.raises(OutputError, match="/dev/full"):
        files.write_with("/dev/full", lambda p: p.write_bytes(b"png" * 10_000))
    assert [q.name for q in tmp_path.iterdir()] == ["f.png"]


def _previous_run(folder: Path) -> dict[str, bytes]:
    writers = {n: (lambda p, n=n: p.write_bytes(f"old {n}".encode())) for n in RUN_OUTPUTS}
    files.publish(folder, writers)
    return {n: (folder / n).read_bytes() for n in RUN_OUTPUTS}


def test_publish_moves_every_output_into_place_and_drops_the_old_ones_not_remade(tmp_path):
    old = _previous_run(tmp_path)
    assert set(old) == set(RUN_OUTPUTS)
    written = files.publish(tmp_path, {"deployment.json": lambda p: p.write_text("new")})
    assert written == [tmp_path / "deployment.json"]
    assert (tmp_path / "deployment.json").read_text() == "new"
    assert not any((tmp_path / n).exists() for n in RUN_OUTPUTS[1:])  # never two runs mixed
    # Hidden entries hold the versions the outputs point into (files.Publication).
    assert sorted(p.name for p in tmp_path.iterdir() if not p.name.startswith(".")) == ["deployment.json"]


def test_a_failed_or_interrupted_publication_leaves_the_previous_run(tmp_path):
    old = _previous_run(tmp_path)

    def boom(p):
        p.write_text("half")
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        files.publish(tmp_path, {"deployment.json": lambda p: p.write_text("new"), "verdict.json": boom})
    assert {n: (tmp_path / n).read_bytes() for n in RUN_OUTPUTS} == old
    with pytest.raises(OutputError, match="figure.png"):
        files.publish(tmp_path, {"figure.png": lambda p: (_ for _ in ()).throw(OSError(28, "No space left"))})
    assert {n: (tmp_path / n).read_bytes() for n in RUN_OUTPUTS} == old
    assert not list(tmp_path.glob(".staging-*"))


def test_a_second_run_into_a_held_folder_is_refused(tmp_path):
    first = Publication(tmp_path, RUN_OUTPUTS)
    try:
        with pytest.raises(OutputError, match=rf"another run is writing into this folder \(pid {os.getpid()}\)"):
            Publication(tmp_path, RUN_OUTPUTS)
    finally:
        first.abort()
    Publication(tmp_path, RUN_OUTPUTS).abort()  # free again


def test_a_killed_run_is_cleaned_up_and_a_committed_one_rolled_forward(tmp_path):
    old = _previous_run(tmp_path)
    # A run killed while staging: its folder is dropped by the next run.
    (tmp_path / ".staging-dead").mkdir()
    (tmp_path / ".staging-dead" / "deployment.json").write_text("half")
    # A run killed after its commit point: the next run finishes moving it in.
    ready = tmp_path / ".ready"
    ready.mkdir()
    (ready / "deployment.json").write_text("committed")
    (ready / ".manifest").write_text("deployment.json\n")
    Publication(tmp_path, RUN_OUTPUTS).abort()
    assert (tmp_path / "deployment.json").read_text() == "committed"
    assert not (tmp_path / "verdict.json").exists()
    assert not ready.exists() and not (tmp_path / ".staging-dead").exists()
    assert old  # the previous run was whole until the committed one replaced it


def test_an_output_folder_that_is_a_file_is_refused(tmp_path):
    (tmp_path / "f").write_text("x")
    for folder in (tmp_path / "f", tmp_path / "f" / "sub"):
        with pytest.raises(OutputError):
            Publication(folder, RUN_OUTPUTS)


def test_referenced_files_hash_every_mesh(tmp_path):
    class O:
        def __init__(self, p):
            self.path = p

    class S:
        path = tmp_path / "scene.toml"
        obstacles = (O(tmp_path / "m" / "rock.stl"), object())

    (tmp_path / "m").mkdir()
    (tmp_path / "m" / "rock.stl").write_bytes(b"solid")
    digests = files.referenced_files_sha256(S())
    assert list(digests) == ["m/rock.stl"] and len(digests["m/rock.stl"]) == 64
