"""The error every reader of a user's file raises (one line naming the file, the key, the
problem), and how a command's process ends on a Ctrl-C once its work is done."""
from __future__ import annotations

from pathlib import Path


class InputError(ValueError):
    """A user's file is wrong. The CLI prints ``str(err)`` and exits with status 2.

    Parameters
    ----------
    path : the file at fault.
    key : dotted key path inside it (``ships[1].position``), or ``""`` for the whole file.
    problem : what is wrong, in words.
    """

    def __init__(self, path: str | Path, key: str, problem: str):
        self.path = str(path)
        self.key = key
        self.problem = problem
        where = f"{self.path}: {key}: " if key else f"{self.path}: "
        super().__init__(one_line(where + problem))


def one_line(text: str) -> str:
    """``text`` with every character that is not printable (line breaks of any kind, a file
    name's control bytes) written as its Python escape, so a message stays on one line."""
    if text.isprintable():
        return text
    return "".join(ch if ch.isprintable() else ch.encode("unicode_escape").decode("ascii") for ch in text)


def settle_late_interrupts() -> None:
    """Call once a command's work is done and its outputs are written: from then on Ctrl-C ends
    the process at once with status 130 and no traceback.

    Without it, a Ctrl-C that lands while the interpreter closes (threads joined, ``atexit``
    hooks) raises :class:`KeyboardInterrupt` wherever it strikes and Python prints a traceback;
    nothing is left that the interrupt could leave half-done, so there is nothing to unwind.
    Only the main thread can set a signal handler; elsewhere this does nothing."""
    import os
    import signal
    import sys
    import threading

    if threading.current_thread() is not threading.main_thread():
        return

    def _end(signum, frame) -> None:  # noqa: ARG001 - the signal handler's signature
        for stream in (sys.stdout, sys.stderr):
            try:
                stream.flush()
            except Exception:  # noqa: BLE001 - a stream mid-write or closed: end anyway
                pass
        os._exit(130)

    signal.signal(signal.SIGINT, _end)
    # The handler runs in the main thread only, and while the main thread waits to join
    # another thread, the kernel may hand the signal to that thread: the handler then waits
    # for the join. Python's own low-level handler also writes the signal's number to the
    # wakeup fd, from whichever thread took it; a daemon thread reading that fd ends the
    # process at once.
    try:
        wake, tell = os.pipe()
        os.set_blocking(tell, False)
        signal.set_wakeup_fd(tell, warn_on_full_buffer=False)
    except (OSError, ValueError):  # no pipe to spare: the handler above still works
        return

    def _watch() -> None:
        while True:
            try:
                got = os.read(wake, 64)
            except OSError:
                return
            if not got:
                return
            if signal.SIGINT in got:
                _end(signal.SIGINT, None)

    threading.Thread(target=_watch, name="uwcover-late-interrupt", daemon=True).start()
