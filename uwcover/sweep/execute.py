"""Run tasks and hand back their rows as they finish: in this process, or on Dask.

:class:`InProcess` runs them one after another (what ``uwcover stats`` and ``uwcover
estimate`` do by default); :class:`OnDask` sends them to a ``distributed`` cluster, either
one started here (:func:`local_cluster`: bound to 127.0.0.1, one thread per worker process,
BLAS and OpenMP pools of one thread) or an existing one (:func:`connect`). A worker that
dies is replaced and its tasks run again elsewhere (Dask's own retry); a task the cluster
gives up on becomes a row with its error text.
"""
from __future__ import annotations

import contextlib
import logging
import os
import sys
import time
import uuid
from typing import Callable, Iterable, Iterator

from uwcover.errors import InputError
from uwcover.sweep.task import run_task, settings_row

#: Set in every worker's environment before it starts (so before numpy or Open3D load):
#: a worker is one core, so every thread pool inside a task has one thread.
ONE_THREAD = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
CONNECT_TIMEOUT_S = 10


class InProcess:
    """Tasks one after another in this process."""

    workers = 1

    def batches(self, tasks: list[dict]) -> Iterator[list[dict]]:
        for task in tasks:
            yield [run_task(task)]

    def close(self, *, now: bool = False) -> None:
        pass


class SideJob:
    """One long task beside a sweep's, on the cluster: submitted ahead of them (a higher
    priority, so a worker starts it first), its progress lines posted by the worker as events
    under its own topic (:func:`poster`) and read back here by :meth:`status`."""

    def __init__(self, client, fn, args: tuple, label: str):
        self.client = client
        self.topic = f"uwcover-{label}-{uuid.uuid4().hex[:8]}"
        self.future = client.submit(fn, *args, self.topic, key=self.topic, pure=False, priority=10)

    def status(self) -> str | None:
        """The last progress line the task posted, or None."""
        try:
            events = self.client.get_events(self.topic)
        except Exception:  # noqa: BLE001 - a status line is never worth a failed study
            return None
        return str(events[-1][1]) if events else None

    def done(self) -> bool:
        return self.future.done()

    def result(self):
        """The task's return value; raises what it raised (the worker's exception)."""
        return self.future.result()


#: Seconds between two progress lines a worker posts (a planner says far more).
POST_EVERY_S = 0.2


def poster(topic: str | None) -> Callable[[str], None] | None:
    """A progress callback for a task on a Dask worker: each line (at most one every
    :data:`POST_EVERY_S`) posted as a worker event under ``topic`` (:class:`SideJob`).
    None outside a worker or without a topic."""
    if topic is None:
        return None
    try:
        from distributed import get_worker

        worker = get_worker()
    except (ImportError, ValueError):
        return None
    last = [0.0]

    def post(text: str) -> None:
        now = time.monotonic()
        if now - last[0] >= POST_EVERY_S:
            last[0] = now
            worker.log_event(topic, text)

    return post


class OnDask:
    """Tasks on a ``distributed.Client``'s cluster; rows come in batches of those done
    together. :meth:`close` closes the client, and ``cluster`` when one was started here."""

    def __init__(self, client, cluster=None):
        self.client, self.cluster = client, cluster

    @property
    def workers(self) -> int:
        return max(1, len(self.client.scheduler_info(n_workers=-1).get("workers", {})))

    def submit(self, fn, *args, label: str) -> SideJob:
        """``fn(*args, topic)`` as one task ahead of the sweep's (:class:`SideJob`)."""
        return SideJob(self.client, fn, args, label)

    def batches(self, tasks: list[dict]) -> Iterator[list[dict]]:
        from distributed import as_completed

        if not tasks:
            return
        token = uuid.uuid4().hex[:8]
        futures = self.client.map(run_task, tasks, key=[f"uwcover-task-{token}-{k}" for k in range(len(tasks))],
                                  pure=False)
        task_of = {f.key: t for f, t in zip(futures, tasks)}
        pending = as_completed(futures, loop=self.client.loop, with_results=True, raise_errors=False)
        del futures  # held by `pending` until done, then released
        for batch in pending.batches():
            rows = []
            for future, result in batch:
                task = task_of.pop(future.key)
                if isinstance(result, BaseException) or not isinstance(result, dict):
                    row = settings_row(task)  # the cluster gave up on it (e.g. KilledWorker)
                    row["error"] = f"{type(result).__name__}: {result}"
                    rows.append(row)
                else:
                    rows.append(result)
                future.release()
            yield rows

    def close(self, *, now: bool = False) -> None:
        """Close the client, and the cluster started here. ``now`` (after an interrupt): end
        that cluster's worker processes first (SIGKILL: a task in flight is lost either
        way), instead of waiting for their tasks, which ignore Ctrl-C, to finish."""
        _quiet_shutdown()
        if now and self.cluster is not None:
            import signal

            for nanny in list(getattr(self.cluster, "workers", {}).values()):
                with contextlib.suppress(Exception):
                    pid = nanny.pid
                    if pid:
                        os.kill(pid, signal.SIGKILL)
        with contextlib.suppress(Exception):
            self.client.close()
        if self.cluster is not None:
            with contextlib.suppress(Exception):
                self.cluster.close()


@contextlib.contextmanager
def _environ(values: dict[str, str]):
    # The nanny takes its workers' pre-spawn environment from os.environ first, then from
    # the config: set both while the cluster starts (restarted workers keep it).
    saved = {k: os.environ.get(k) for k in values}
    os.environ.update(values)
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def local_cluster(workers: int | None = None) -> OnDask:
    """A ``distributed.LocalCluster`` on this machine: ``workers`` processes (default: the
    cores), one thread each, bound to 127.0.0.1, no dashboard. The worker processes do not
    take Ctrl-C (:func:`_workers_ignore_interrupts`): this process ends them."""
    dask, distributed = _dask()
    n = workers or _cores()
    pre = {**dask.config.get("distributed.nanny.pre-spawn-environ", {}), **ONE_THREAD}
    _workers_ignore_interrupts()
    cluster = None
    try:
        with dask.config.set({"distributed.nanny.pre-spawn-environ": pre}), _environ(ONE_THREAD):
            cluster = distributed.LocalCluster(
                n_workers=n, threads_per_worker=1, processes=True, host="127.0.0.1",
                dashboard_address=None, silence_logs=logging.ERROR, env=dict(ONE_THREAD),
                # No dashboard; the scheduler's health routes on a free loopback port (its
                # default, 8787, may be another cluster's).
                scheduler_kwargs={"dashboard_address": "127.0.0.1:0"})
        client = distributed.Client(cluster, set_as_default=False)
    except BaseException:  # Ctrl-C while it starts: the half-started cluster goes quietly
        _quiet_shutdown()
        if cluster is not None:
            with contextlib.suppress(BaseException):
                cluster.close(timeout=5)
        # Dask's exit hook would close the half-built one and fail on its half-started
        # workers (a traceback at exit); they exit with this process anyway.
        with contextlib.suppress(Exception):
            import atexit

            from distributed.deploy import spec

            atexit.unregister(spec.close_clusters)
        raise
    return OnDask(client, cluster)


def _quiet_shutdown() -> None:
    """Dask's and asyncio's logs off for a cluster's shutdown. Closing one after an interrupt
    (or half started) cancels its pending calls: each is logged as an ERROR with a
    traceback (``Task exception was never retrieved``, ``Nanny failed to start``), about
    Dask's own shutdown, nothing the user can act on."""
    prefixes = ("distributed", "asyncio", "tornado")
    # Dask's logging config gives some children levels of their own (``tornado.application:
    # error``, ``distributed.client: warning``): each named logger is set, not only the roots.
    names = [n for n in logging.root.manager.loggerDict if n.split(".")[0] in prefixes]
    for name in (*prefixes, "tornado.application", *names):
        logging.getLogger(name).setLevel(logging.CRITICAL)


def _workers_ignore_interrupts() -> None:
    """Every worker process ``multiprocessing`` spawns from here on (Dask's, restarted ones
    too) starts in a session of its own, and ignores SIGINT from its first line of Python.

    A terminal's Ctrl-C goes to every process of the foreground group: Dask's worker
    processes too, each of which printed a ``KeyboardInterrupt`` traceback before the sweep's
    ``uwcover: interrupted``; this process closes the cluster on its way out instead, and a
    worker whose parent dies exits at once (Dask's own watch on its pipe). Ignoring SIGINT
    here while the workers start would be inherited, but a Ctrl-C in that second would be
    lost (another thread takes it and drops it), and Dask spawns from its own thread, where
    no handler can be set. So the spawn itself does it: through ``setsid`` (util-linux) when
    there is one, so no signal meant for the terminal's group reaches the worker even while
    its interpreter starts; and the interpreter's command line sets SIGINT ignored
    (``-c "import signal; signal.signal(...); spawn_main(...)"``), where there is no setsid."""
    import shutil
    from multiprocessing import spawn, util

    if getattr(util.spawnv_passfds, "uwcover_own_session", False):
        return
    setsid = shutil.which("setsid")
    spawn_fds, command_line = util.spawnv_passfds, spawn.get_command_line

    def spawnv_passfds(path, args, passfds):
        if setsid and "--multiprocessing-fork" in args:  # a spawned interpreter, nothing else
            return spawn_fds(os.fsencode(setsid), [setsid, os.fsdecode(path), *args[1:]], passfds)
        return spawn_fds(path, args, passfds)

    def get_command_line(**kwds):
        cmd = list(command_line(**kwds))
        if "-c" in cmd[:-1]:  # a frozen executable has no -c: left as it is
            k = cmd.index("-c") + 1
            cmd[k] = "import signal; signal.signal(signal.SIGINT, signal.SIG_IGN); " + cmd[k]
        return cmd

    spawnv_passfds.uwcover_own_session = True
    util.spawnv_passfds, spawn.get_command_line = spawnv_passfds, get_command_line


def _cores() -> int:
    if hasattr(os, "sched_getaffinity"):
        return len(os.sched_getaffinity(0))
    return os.cpu_count() or 1


def connect(address: str, timeout: float | None = None) -> OnDask:
    """A client of the running Dask scheduler at ``address`` (``tcp://HOST:PORT``); raises
    :class:`InputError` when nothing answers within ``timeout`` seconds (default
    :data:`CONNECT_TIMEOUT_S`)."""
    _, distributed = _dask()
    timeout = timeout or CONNECT_TIMEOUT_S
    try:
        client = distributed.Client(address, timeout=timeout, set_as_default=False)
    except (OSError, TimeoutError, ValueError) as err:
        raise InputError(address, "", f"no Dask scheduler answered within {timeout:g} s "
                         f"({type(err).__name__}: {str(err).splitlines()[0] if str(err) else ''})") from None
    return OnDask(client)


def _dask():
    try:
        import dask
        import distributed
    except ImportError:
        raise InputError("dask", "", "a sweep on a cluster needs the study extra: "
                         "pip install 'uwcover[study]'") from None
    return dask, distributed


def executor(workers: int | None = None, scheduler: str | None = None, *, default_local: bool = True):
    """Where tasks run: ``scheduler`` (an address) > ``workers`` (0: this process; N: a
    local cluster of N) > the default (a local cluster of one worker a core, or this
    process when not ``default_local``)."""
    if scheduler:
        return connect(scheduler)
    if workers == 0 or (workers is None and not default_local):
        return InProcess()
    return local_cluster(workers)


class Progress:
    """``done/total (failed), ETA`` on one stderr line that rewrites itself, when stderr is a
    terminal; silent otherwise."""

    def __init__(self, total: int, label: str = "sweep", stream=None, force: bool = False):
        self.stream = stream or sys.stderr
        self.on = force or self.stream.isatty()
        self.total, self.label = total, label
        self.done = self.failed = 0
        self.t0 = time.monotonic()

    def __call__(self, rows: list[dict]) -> None:
        self.done += len(rows)
        self.failed += sum(r.get("error") is not None for r in rows)
        if not self.on:
            return
        rate = self.done / max(time.monotonic() - self.t0, 1e-9)
        left = (self.total - self.done) / rate if rate > 0 else float("inf")
        eta = "" if self.done >= self.total else f", ETA {_duration(left)}"
        line = f"{self.label}: {self.done}/{self.total} done, {self.failed} failed{eta}"
        end = "\n" if self.done >= self.total else "\r"
        print(f"\r{line:<70}", end=end, file=self.stream, flush=True)


def _duration(s: float) -> str:
    if s == float("inf"):
        return "?"
    s = int(round(s))
    return f"{s // 3600}h{s % 3600 // 60:02d}m" if s >= 3600 else f"{s // 60}m{s % 60:02d}s"


def run_tasks(tasks: Iterable[dict], where=None, *, on_rows: Callable[[list[dict]], None] | None = None,
              progress: Callable[[list[dict]], None] | None = None, collect: bool = True) -> list[dict]:
    """Run ``tasks`` on ``where`` (default: this process); each batch of rows goes to
    ``on_rows`` (a store) as soon as it is done, then to ``progress``. Returns the rows in
    the tasks' order when ``collect``."""
    tasks = list(tasks)
    where = where or InProcess()
    got: dict[str, dict] = {}
    for rows in where.batches(tasks):
        if on_rows is not None:
            on_rows(rows)
        if progress is not None:
            progress(rows)
        if collect:
            got.update((r["key"], r) for r in rows)
    return [got[t["key"]] for t in tasks if t["key"] in got] if collect else []
