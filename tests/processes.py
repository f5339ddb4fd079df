"""Processes the tests start: each ends with its test, however the test ends, and the session
fails when one is still running at its end (tests/conftest.py)."""
from __future__ import annotations

import os
import signal
import subprocess
import uuid
from collections.abc import Iterator
from contextlib import contextmanager

import psutil

#: Set in this session's environment and so inherited by all it starts: a process whose
#: parent died is adopted by init and is no longer anyone's descendant, but it still carries
#: the mark (the leaked Rerun server of issue 19 was such a grandchild).
MARK = "UWCOVER_TEST_SESSION"


def mark_session() -> str:
    token = f"{os.getpid()}-{uuid.uuid4().hex}"
    os.environ[MARK] = token
    return token


def _interpreters_own(p: psutil.Process) -> bool:
    """multiprocessing's resource tracker (Dask's nannies start one): it lives as long as
    this interpreter, by design, and ends when its pipe from this process closes."""
    try:
        return p.ppid() == os.getpid() and "multiprocessing.resource_tracker" in " ".join(p.cmdline())
    except psutil.Error:
        return False


def _alive(p: psutil.Process) -> bool:
    try:
        # A zombie has ended; only its parent can reap it (init, for an adopted one).
        return p.status() != psutil.STATUS_ZOMBIE
    except psutil.NoSuchProcess:
        return False


def started_here(token: str) -> list[psutil.Process]:
    """Processes still running that this process started: its descendants, and every
    process whose environment carries ``token``."""
    me = psutil.Process()
    found = {p.pid: p for p in me.children(recursive=True)}
    for p in psutil.process_iter():
        if p.pid in found or p.pid == me.pid:
            continue
        try:
            if p.environ().get(MARK) == token:
                found[p.pid] = p
        except (psutil.Error, OSError):  # gone, a zombie, or not ours to read
            pass
    return [p for p in found.values() if _alive(p) and not _interpreters_own(p)]


def describe(p: psutil.Process) -> str:
    try:
        return f"pid {p.pid}: {' '.join(p.cmdline()) or p.name()}"
    except psutil.Error:
        return f"pid {p.pid}"


def kill_all(procs: list[psutil.Process]) -> None:
    """SIGKILL ``procs`` and what they started, and reap those that are this process's."""
    everyone = {p.pid: p for p in procs}
    for p in procs:
        try:
            everyone.update((c.pid, c) for c in p.children(recursive=True))
        except psutil.Error:
            pass
    for p in everyone.values():
        try:
            p.kill()
        except psutil.Error:
            pass
    psutil.wait_procs(list(everyone.values()), timeout=10)


@contextmanager
def spawned(args, **popen) -> Iterator[subprocess.Popen]:
    """``subprocess.Popen(args, **popen)``, ended when the block exits, however it exits,
    with everything it started: it leads a process group of its own, and the whole group is
    killed at the end. Its pipes are drained and closed."""
    proc = subprocess.Popen(args, start_new_session=True, **popen)
    try:
        yield proc
    finally:
        end_group(proc)


def end_group(proc: subprocess.Popen) -> None:
    """Kill ``proc``'s process group (``proc`` started with ``start_new_session``) and reap it."""
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except ProcessLookupError:  # the group has ended
        pass
    try:
        proc.communicate(timeout=10)
    except subprocess.TimeoutExpired:  # a pipe held open by a process that left the group
        pass  # (the session's check names it)
    except (ValueError, OSError):  # pipes the test already closed
        pass
    finally:
        for pipe in (proc.stdin, proc.stdout, proc.stderr):
            if pipe is not None:
                pipe.close()
        proc.wait(10)


@contextmanager
def ended_children() -> Iterator[None]:
    """Kills, when the block exits, the processes this process started inside it and that
    are still running: for code that starts processes and may not end them when it fails
    (bench/hostile.py's kill trials, a Dask cluster that did not come up)."""
    before = {p.pid for p in psutil.Process().children(recursive=True)}
    try:
        yield
    finally:
        kill_all([p for p in psutil.Process().children(recursive=True)
                  if p.pid not in before and _alive(p) and not _interpreters_own(p)])
