"""A run's outputs are published in one atomic step: a publication killed (SIGKILL) at any of
its renames leaves a folder that shows the whole previous run or the whole new one, never a
mix; the next publication into the folder cleans up what the killed one left.

No strace needed: the publication runs in a subprocess whose ``os.rename`` and ``os.replace``
are wrapped to SIGKILL the process at their Nth call, for every N up to one past the last."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from uwcover import files
from uwcover.files import CURRENT, RUN_OUTPUTS, STAGING_PREFIX, VERSION_PREFIX, Publication

ROOT = Path(__file__).resolve().parents[1]
ENV = dict(os.environ, PYTHONPATH=str(ROOT))

# argv: folder, N (0: never kill), "before" or "after" the Nth rename, then the names to
# write. Prints the renames it made.
KILLER = """
import os, signal, sys
from uwcover import files
folder, n_kill, when, names = sys.argv[1], int(sys.argv[2]), sys.argv[3], sys.argv[4:]
calls = [0]
def wrap(real):
    def call(*args, **kwargs):
        calls[0] += 1
        if calls[0] == n_kill and when == "before":
            os.kill(os.getpid(), signal.SIGKILL)
        out = real(*args, **kwargs)
        if calls[0] == n_kill:
            os.kill(os.getpid(), signal.SIGKILL)
        return out
    return call
os.rename, os.replace = wrap(os.rename), wrap(os.replace)
files.publish(folder, {n: (lambda p, n=n: p.write_bytes(b"new " + n.encode())) for n in names})
print(calls[0])
"""


def publish_killed(folder: Path, n_kill: int, names, when: str = "after") -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", KILLER, str(folder), str(n_kill), when, *names],
                          capture_output=True, text=True, timeout=30, env=ENV)


def shown(folder: Path) -> dict[str, bytes | None]:
    """What a reader finds under each output name (following symlinks); None: absent."""
    out = {}
    for n in RUN_OUTPUTS:
        try:
            out[n] = (folder / n).read_bytes()
        except FileNotFoundError:
            out[n] = None
    return out


def old_run_by_this_version(folder: Path, names) -> None:
    files.publish(folder, {n: (lambda p, n=n: p.write_bytes(b"old " + n.encode())) for n in names})


def old_run_as_plain_files(folder: Path, names) -> None:
    """A folder as uwcover 0.2 left it: the outputs are plain files."""
    folder.mkdir(parents=True, exist_ok=True)
    for n in names:
        (folder / n).write_bytes(b"old " + n.encode())


def tidy(folder: Path) -> list[str]:
    """What recovery must have removed: staging, unreferenced versions, dangling names."""
    left = [p.name for p in folder.glob(STAGING_PREFIX + "*")]
    current = os.readlink(folder / CURRENT) if (folder / CURRENT).is_symlink() else None
    left += [p.name for p in folder.glob(VERSION_PREFIX + "*") if p.name != current]
    left += [n for n in RUN_OUTPUTS if os.path.lexists(folder / n) and not (folder / n).exists()]
    left += [p.name for p in folder.iterdir() if p.name.endswith((".new", ".link", ".adopt"))]
    return left


CASES = {
    # name: (how the old run was written, its names, the new run's names)
    "all four over all four": (old_run_by_this_version, RUN_OUTPUTS, RUN_OUTPUTS),
    "all four over plain files of 0.2": (old_run_as_plain_files, RUN_OUTPUTS, RUN_OUTPUTS),
    "two over all four (the others go)": (old_run_by_this_version, RUN_OUTPUTS, RUN_OUTPUTS[:2]),
    "all four over two": (old_run_by_this_version, RUN_OUTPUTS[:2], RUN_OUTPUTS),
    "two over plain files of 0.2": (old_run_as_plain_files, RUN_OUTPUTS, ("deployment.json", "figure.png")),
    "into an empty folder": (lambda folder, names: folder.mkdir(), (), RUN_OUTPUTS),
}


@pytest.mark.parametrize("case", list(CASES))
def test_a_publication_killed_at_any_rename_shows_one_whole_run(tmp_path, case):
    make_old, old_names, new_names = CASES[case]
    old = {n: (b"old " + n.encode() if n in old_names else None) for n in RUN_OUTPUTS}
    new = {n: (b"new " + n.encode() if n in new_names else None) for n in RUN_OUTPUTS}

    whole = tmp_path / "whole"
    make_old(whole, old_names)
    done = publish_killed(whole, 0, new_names)
    assert done.returncode == 0, done.stderr
    renames = int(done.stdout)
    assert renames >= 2  # the version folder into place, then .current: the commit point
    assert shown(whole) == new and tidy(whole) == []

    outcomes = []
    kills = [(1, "before")] + [(n, "after") for n in range(1, renames + 1)]
    for n_kill, when in kills:
        at = f"killed {when} rename {n_kill} of {renames}"
        folder = tmp_path / f"k{n_kill}{when}"
        make_old(folder, old_names)
        proc = publish_killed(folder, n_kill, new_names, when)
        assert proc.returncode == -signal.SIGKILL, (at, proc.stderr)
        now = shown(folder)
        assert now in (old, new), f"{at}: the folder mixes two runs: {now}"
        outcomes.append("new" if now == new else "old")
        Publication(folder, RUN_OUTPUTS).abort()  # what the next run does first
        assert shown(folder) == now, f"{at}: recovery changed what the folder shows"
        assert tidy(folder) == [], f"{at}: left after recovery: {tidy(folder)}"
    # Killed before the commit point: the old run; after it: the new one. One switch, at one
    # rename: the last.
    assert outcomes == ["old"] * renames + ["new"], outcomes


def test_every_name_flips_at_the_one_rename_of_current(tmp_path):
    old_run_by_this_version(tmp_path, RUN_OUTPUTS)
    for n in RUN_OUTPUTS:
        assert os.readlink(tmp_path / n) == f"{CURRENT}/{n}"
    version = os.readlink(tmp_path / CURRENT)
    assert version.startswith(VERSION_PREFIX) and "/" not in version
    assert sorted(p.name for p in (tmp_path / version).iterdir()) == sorted(RUN_OUTPUTS)


def test_a_run_of_some_outputs_keeps_the_others_when_names_say_so(tmp_path):
    old_run_by_this_version(tmp_path, RUN_OUTPUTS)
    files.publish(tmp_path, {"deployment.json": lambda p: p.write_bytes(b"new")},
                  names=("deployment.json",))
    assert shown(tmp_path) == {"deployment.json": b"new", "verdict.json": b"old verdict.json",
                               "recording.rrd": b"old recording.rrd", "figure.png": b"old figure.png"}
    assert tidy(tmp_path) == []


def test_a_plain_file_in_place_of_an_output_that_is_a_directory_is_refused(tmp_path):
    (tmp_path / "verdict.json").mkdir()
    with pytest.raises(files.OutputError, match=r"verdict.json: is not a regular file"):
        Publication(tmp_path, RUN_OUTPUTS)
