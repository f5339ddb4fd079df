"""The error every reader of a user's file raises (one line naming the file, the key, the
problem), and how a command's process meets signals and a closed stdout: SIGTERM raised as
:class:`Terminated` (so whatever cleans up after Ctrl-C cleans up after it), a reader that
left a pipe (``| head``) turned into a quiet end (:class:`QuietStdout`), and a Ctrl-C once
the work is done ending the process at once (:func:`settle_late_interrupts`). Every
command's guard (``uwcover.cli.guard``, ``uwcover_verify.cli.main``) maps these to the exit
statuses below.

And how a command meets its terminal, the one place for both command lines (``uwcover`` and
``verify``, which may import nothing else of the engine): ``-q`` and ``-v``
(:func:`add_output_flags`, :func:`setup_output`; ``-q`` prints nothing but errors, ``-v``
adds log lines through :mod:`logging`), what a command prints (:func:`echo`), and progress
bars with an ETA on stderr (:func:`progress_bar`, drawn by ``rich``), off when stderr is not
a terminal or under ``-q``, so pipes and CI logs stay clean."""
from __future__ import annotations

import argparse
import logging
import re
import sys
import time
from pathlib import Path
from typing import Any

#: Exit statuses of the shell's convention, 128 + the signal: Ctrl-C (SIGINT), SIGTERM, and
#: a closed stdout (SIGPIPE: what ``yes | head -1`` reports for ``yes``).
EXIT_INTERRUPTED, EXIT_TERMINATED, EXIT_PIPE = 130, 143, 141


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


def read_bounded(path: Path, limit: int, what: str) -> bytes:
    """At most ``limit + 1`` bytes of ``path`` [bytes]; more than ``limit`` is refused, as is
    a file that cannot be read (an :class:`InputError` naming ``what``). A device or a pipe
    is read as far as that too, never to its end."""
    try:
        with open(path, "rb") as f:
            raw = f.read(limit + 1)
    except OSError as err:
        raise InputError(path, "", f"cannot read {what}: {err.strerror or err}") from None
    if len(raw) > limit:
        raise InputError(path, "", f"larger than the limit of {limit // 2**20} MB for a {what} "
                         f"(reading stopped at {limit + 1:,} bytes)")
    return raw


def one_line(text: str) -> str:
    """``text`` with every character that is not printable (line breaks of any kind, a file
    name's control bytes) written as its Python escape, so a message stays on one line."""
    if text.isprintable():
        return text
    return "".join(ch if ch.isprintable() else ch.encode("unicode_escape").decode("ascii") for ch in text)


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised in the main thread like Ctrl-C's :class:`KeyboardInterrupt` (a subclass,
    so every ``except KeyboardInterrupt`` and ``finally`` that cleans up after one cleans up
    after this too); the guard ends the process with :data:`EXIT_TERMINATED`."""


class MissingExtra(ModuleNotFoundError):
    """An optional dependency is not installed. Exit status 2: the message names the extra to
    install (``pip install "uwcover[cpu]"``)."""


def interrupt_status(err: BaseException) -> tuple[int, str]:
    """(exit status, word) of an interrupt: 143 "terminated" for :class:`Terminated`, 130
    "interrupted" for any other :class:`KeyboardInterrupt`."""
    if isinstance(err, Terminated):
        return EXIT_TERMINATED, "terminated"
    return EXIT_INTERRUPTED, "interrupted"


def take_signals() -> None:
    """From now on, in the main thread, Ctrl-C raises :class:`KeyboardInterrupt` and SIGTERM
    :class:`Terminated` (once; a second SIGTERM while cleaning up is ignored so the cleanup
    finishes), never inside a garbage collector callback or a ``__del__``.

    Python prints an exception raised there as "Exception ignored in ..." with its traceback
    and goes on as if nothing happened: the interrupt is lost (a sweep's Dask scheduler runs
    such a callback on every full collection). Landing there, the handler asks for the signal
    again a moment later from a timer thread (:func:`_again`), to be raised once that code has
    returned. Only the
    main thread can set a handler; elsewhere this does nothing."""
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        return

    def _interrupt(signum, frame) -> None:  # noqa: ARG001 - the signal handler's signature
        if _in_swallowing_code(frame):
            _again(signum)
            return
        if signum == signal.SIGTERM:
            signal.signal(signal.SIGTERM, signal.SIG_IGN)
            raise Terminated()
        raise KeyboardInterrupt()

    signal.signal(signal.SIGINT, _interrupt)
    signal.signal(signal.SIGTERM, _interrupt)


#: How long the handler waits before asking again for a signal that landed in code that
#: swallows exceptions [s].
AGAIN_AFTER_S = 0.02


def _again(signum: int) -> None:
    """Ask for ``signum`` again from another thread, a moment later. Asked from the handler
    itself, the signal would be handled at once, still inside the code that swallows it, and
    the handler would ask again without end (a RecursionError printed from the gc callback):
    from a timer the main thread first returns from that code."""
    import _thread
    import threading

    timer = threading.Timer(AGAIN_AFTER_S, _thread.interrupt_main, args=(signum,))
    timer.daemon = True
    timer.start()


def _in_swallowing_code(frame) -> bool:
    """``frame`` (or a caller) is a gc callback or a ``__del__``, where a raised exception is
    printed and dropped."""
    import gc

    codes = set()
    for cb in gc.callbacks:
        code = getattr(cb, "__code__", None) or getattr(getattr(cb, "__func__", None), "__code__", None)
        if code is not None:
            codes.add(code)
    while frame is not None:
        if frame.f_code in codes or frame.f_code.co_name == "__del__":
            return True
        frame = frame.f_back
    return False


class QuietStdout:
    """``sys.stdout`` that survives its reader leaving (``uwcover verify ... | head -1``): the
    first write or flush that meets a closed pipe sends fd 1 to ``/dev/null``, so the work
    goes on (a run still publishes its files), what is printed after is dropped, and
    :attr:`broken` tells the guard to end with :data:`EXIT_PIPE` instead of a traceback or a
    Python "Exception ignored" at exit."""

    def __init__(self, stream):
        self._stream = stream
        self.broken = False

    def _lost(self) -> None:
        import os

        self.broken = True
        try:
            fd = os.open(os.devnull, os.O_WRONLY)
            os.dup2(fd, self._stream.fileno())
            os.close(fd)
        except (OSError, ValueError):
            pass

    def write(self, text: str) -> int:
        try:
            return self._stream.write(text)
        except BrokenPipeError:
            self._lost()
            return len(text)

    def flush(self) -> None:
        try:
            self._stream.flush()
        except BrokenPipeError:
            self._lost()
            try:  # what was buffered goes to /dev/null now
                self._stream.flush()
            except OSError:
                pass

    def __getattr__(self, name: str):
        return getattr(self._stream, name)


def quiet_stdout() -> QuietStdout:
    """Put a :class:`QuietStdout` in ``sys.stdout`` (once) and return it."""
    if not isinstance(sys.stdout, QuietStdout):
        sys.stdout = QuietStdout(sys.stdout)
    return sys.stdout


def stdout_lost() -> bool:
    """Flush stdout; whether its reader has left (a closed pipe)."""
    out = sys.stdout
    if isinstance(out, QuietStdout):
        out.flush()
        return out.broken
    try:
        out.flush()
    except BrokenPipeError:
        QuietStdout(out)._lost()
        return True
    except (OSError, ValueError, AttributeError):
        pass
    return False


def settle_late_interrupts() -> None:
    """Call once a command's work is done and its outputs are written: from then on Ctrl-C ends
    the process at once with status 130 and no traceback.

    Without it, a Ctrl-C that lands while the interpreter closes (threads joined, ``atexit``
    hooks) raises :class:`KeyboardInterrupt` wherever it strikes and Python prints a traceback;
    nothing is left that the interrupt could leave half-done, so there is nothing to unwind.
    Only the main thread can set a signal handler; elsewhere this does nothing."""
    import os
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        return

    def _end(signum, frame) -> None:  # noqa: ARG001 - the signal handler's signature
        for stream in (sys.stdout, sys.stderr):
            try:
                stream.flush()
            except Exception:  # noqa: BLE001 - a stream mid-write or closed: end anyway
                pass
        os._exit(EXIT_TERMINATED if signum == signal.SIGTERM else EXIT_INTERRUPTED)

    signal.signal(signal.SIGINT, _end)
    signal.signal(signal.SIGTERM, _end)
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
            if signal.SIGTERM in got:
                _end(signal.SIGTERM, None)

    threading.Thread(target=_watch, name="uwcover-late-interrupt", daemon=True).start()


def say(text: str) -> None:
    """``text`` on stderr, when stderr is still there (``2>&1 | head`` closes it too)."""
    try:
        print(text, file=sys.stderr, flush=True)
    except (OSError, ValueError):
        pass


class OneLineParser(argparse.ArgumentParser):
    """An :class:`argparse.ArgumentParser` whose usage errors are one line, ``PROG: error:
    MESSAGE (try 'PROG --help')``, exit status 2, instead of the usage block (its
    sub-commands' parsers are of this class too)."""

    def error(self, message: str):
        say(one_line(f"{self.prog}: error: {message} (try '{self.prog} --help')"))
        raise SystemExit(2)


def path_arg(text: str) -> Path:
    """An argparse ``type`` for a path flag: the empty string (``--out ''``, which would mean
    the current folder) is refused."""
    if not text.strip():
        raise argparse.ArgumentTypeError("must not be empty: give a path")
    return Path(text)


# -- the terminal: -q, -v, what a command prints, progress bars ---------------------------

#: The loggers ``-v`` turns on (every module logs under one of them: ``uwcover.cli.run``).
LOGGERS = ("uwcover", "uwcover_verify")


class _Output:
    quiet = False      # -q: nothing but errors
    verbose = 0        # -v: log lines (INFO), -vv: debug lines too
    bars: bool | None = None  # None: when stderr is a terminal (tests force it either way)


def add_output_flags(p: argparse.ArgumentParser) -> None:
    """``-q/--quiet`` and ``-v/--verbose``, the same on every command."""
    group = p.add_mutually_exclusive_group()
    group.add_argument("-q", "--quiet", action="store_true",
                       help="print nothing but errors (the exit status tells the outcome; data sent "
                       "to '-' still goes to stdout)")
    group.add_argument("-v", "--verbose", action="count", default=0,
                       help="add log lines on stderr (-vv: debug lines too)")


class _StderrHandler(logging.StreamHandler):
    """Writes to whatever ``sys.stderr`` is when a line is logged (a live progress bar puts
    its own there, which prints lines above the bar), never to a closed stream."""

    def __init__(self) -> None:
        super().__init__(sys.stderr)

    @property  # type: ignore[override]
    def stream(self):  # noqa: D401 - logging reads the attribute
        return sys.stderr

    @stream.setter
    def stream(self, value) -> None:  # logging sets it in __init__; the property decides
        pass

    def handleError(self, record) -> None:  # stderr closed (2>&1 | head): drop the line
        pass


def setup_output(quiet: bool = False, verbose: int = 0, *, prog: str = "uwcover") -> None:
    """Apply ``-q`` / ``-v`` for this command: what :func:`echo`, :func:`progress_bar` and
    the loggers under :data:`LOGGERS` do from now on. ``-v`` logs INFO lines, ``-vv`` DEBUG
    ones, as ``PROG: [logger] message`` on stderr; without it only warnings, and under ``-q``
    only errors."""
    _Output.quiet, _Output.verbose = bool(quiet), int(verbose or 0)
    level = logging.ERROR if quiet else {0: logging.WARNING, 1: logging.INFO}.get(_Output.verbose, logging.DEBUG)
    for name in LOGGERS:
        logger = logging.getLogger(name)
        for handler in [h for h in logger.handlers if isinstance(h, _StderrHandler)]:
            logger.removeHandler(handler)
        handler = _StderrHandler()
        handler.setFormatter(logging.Formatter(f"{prog}: [%(name)s] %(message)s"))
        logger.addHandler(handler)
        logger.setLevel(level)
        logger.propagate = False


def is_quiet() -> bool:
    """``-q`` was given: print nothing but errors."""
    return _Output.quiet


def echo(*parts: object, file=None, **kwargs: Any) -> None:
    """``print``, unless ``-q``: what a command says (its summary, "wrote FILE")."""
    if not _Output.quiet:
        print(*parts, file=file, **kwargs)


def bars_on(stream=None) -> bool:
    """Whether progress bars are drawn: not under ``-q``, and only on a terminal."""
    if _Output.quiet:
        return False
    if _Output.bars is not None:
        return _Output.bars
    stream = sys.stderr if stream is None else stream
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):  # closed, or not a file
        return False


#: Seconds between two redraws of a bar (the work calls far more often).
BAR_REDRAW_S = 0.1
_COUNT = re.compile(r"(\d[\d,]*)\s*/\s*(\d[\d,]*)")


class Bar:
    """One progress bar on stderr, with the time spent and an ETA (``rich``). Use it as a
    context manager; every method is a no-op when the bar is off (:func:`bars_on`).

    - :meth:`stage` ``(name, fraction)``: the verifier's callback; a new stage starts the bar
      (and its ETA) again;
    - :meth:`text` ``(line)``: a planner's status line; its first ``n/N`` sets the bar;
    - :meth:`rows` ``(rows)``: a sweep's callback, one step a row, failed rows counted.
    """

    def __init__(self, label: str, total: float | None = None, *, counts: bool = False, on: bool | None = None):
        self.label, self.total, self.counts = label, total, counts
        self.on = bars_on() if on is None else on
        self.done = 0.0
        self.failed = 0
        self._stage: str | None = None
        self._last = 0.0
        self._progress = self._task = None
        self._closed = False

    def __enter__(self) -> Bar:
        return self  # drawn from the first update on: a step that reports nothing draws nothing

    def _start(self) -> None:
        if self._progress is not None or not self.on or self._closed:
            return
        try:
            self._begin()
        except ImportError:  # rich missing from an odd install: no bar, same work
            self.on = False

    def _begin(self) -> None:
        from rich.console import Console
        from rich.progress import (BarColumn, MofNCompleteColumn, Progress, TaskProgressColumn,
                                   TextColumn, TimeElapsedColumn, TimeRemainingColumn)

        done = MofNCompleteColumn() if self.counts else TaskProgressColumn()
        # No refresh thread (redrawn by the work itself, at most every BAR_REDRAW_S), and stdout
        # left alone: it may be a pipe, or the bytes of '-o -'.
        self._progress = Progress(TextColumn("{task.description}"), BarColumn(), done, TimeElapsedColumn(),
                                  TextColumn("ETA"), TimeRemainingColumn(),
                                  console=Console(file=sys.stderr, force_terminal=_Output.bars or None),
                                  auto_refresh=False,
                                  redirect_stdout=False, redirect_stderr=True, transient=False)
        self._progress.start()
        self._task = self._progress.add_task(self.label, total=self.total)

    def __exit__(self, *exc) -> None:
        self._closed = True
        if self._progress is not None:
            try:
                self._progress.refresh()
                self._progress.stop()
            except (OSError, ValueError):  # stderr closed under us
                pass
            self._progress = None

    def update(self, done: float, total: float | None = None, description: str | None = None,
               *, force: bool = False) -> None:
        """Set the bar to ``done`` of ``total``."""
        self.done = done
        if total is not None:
            self.total = total
        self._start()
        if self._progress is None:
            return
        self._progress.update(self._task, completed=done, total=self.total,
                              description=description)
        now = time.monotonic()
        if force or now - self._last >= BAR_REDRAW_S:
            self._last = now
            try:
                self._progress.refresh()
            except (OSError, ValueError):
                pass

    def echo(self, text: str) -> None:
        """Print ``text`` on stdout (not under ``-q``), above the bar when both are one
        terminal (a line printed under it would be drawn over)."""
        if _Output.quiet:
            return
        if self._progress is not None and _same_terminal():
            try:
                self._progress.console.print(text, markup=False, highlight=False, soft_wrap=True)
                return
            except (OSError, ValueError):
                pass
        print(text)

    def stage(self, name: str, fraction: float) -> None:
        self._start()
        if self._progress is not None and name != self._stage:
            self._stage = name
            self._progress.reset(self._task, total=1.0, description=f"{self.label}: {name}")
        self.update(min(max(fraction, 0.0), 1.0), 1.0, force=fraction >= 1.0)

    def text(self, line: str) -> None:
        self._start()
        found = _COUNT.search(line)
        if found is None:
            self.update(self.done, description=f"{self.label}: {line}")
            return
        n, total = (int(g.replace(",", "")) for g in found.groups())
        if self._progress is not None and total != self.total:
            self._progress.reset(self._task, total=total)
        self.update(n, total, description=f"{self.label}: {line}")

    def rows(self, rows: list[dict]) -> None:
        self.failed += sum(r.get("error") is not None for r in rows)
        failed = f" ({self.failed} failed)" if self.failed else ""
        self.update(self.done + len(rows), description=f"{self.label}{failed}",
                    force=self.total is not None and self.done + len(rows) >= self.total)


def _same_terminal() -> bool:
    import os

    try:
        return sys.stdout.isatty() and os.path.samestat(os.fstat(sys.stdout.fileno()), os.fstat(sys.stderr.fileno()))
    except (AttributeError, OSError, ValueError):
        return False


def progress_bar(label: str, total: float | None = None, *, counts: bool = False) -> Bar:
    """A :class:`Bar` for one long step (``with progress_bar("sweep", 800, counts=True) as
    bar: ... on_rows=bar.rows``); drawn only on a terminal and not under ``-q``."""
    return Bar(label, total, counts=counts)
