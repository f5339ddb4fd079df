"""The voxel checks on a Dask cluster: the slabs as tasks, the joins across their faces here.

Each slab (:func:`verify.blocks.scan_slab`) is a pure function of the inputs every slab
shares (:class:`verify.blocks.SlabInputs`: the grid, the obstacles' meshes, the robots) and
its x range, so a worker gives the answer this process would. The shared inputs are sent
once to every worker (``scatter(..., broadcast=True)``); each task carries only its range,
and a worker rebuilds the obstacles' Open3D scenes once, when the inputs arrive. Results
come back as they finish and are joined in slab order (:func:`verify.blocks.scan`), so the
verdict is the one a single process gives, byte for byte. A worker holds one slab's working
arrays at a time (one thread a worker), the slab budget ``block_voxels``.

:func:`cluster` gives the client: a local cluster of N single-threaded worker processes,
started and closed here, or an existing scheduler's. ``dask.distributed`` comes with the
``study`` extra.
"""
from __future__ import annotations

import contextlib
import logging
import os
import signal
import uuid
from collections.abc import Callable, Iterator
from typing import Any

from uwcover.errors import InputError, MissingExtra

#: Seconds a scheduler has to answer before ``--scheduler`` is refused.
CONNECT_TIMEOUT_S = 10
#: Each worker is one core: every thread pool inside a task gets one thread.
ONE_THREAD = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


def _distributed():
    try:
        import distributed
    except ImportError:
        raise MissingExtra("dask.distributed is not installed (the verifier on a cluster needs it): "
                           "pip install 'uwcover[study]'") from None
    return distributed


@contextlib.contextmanager
def cluster(workers: int | None = None, scheduler: str | None = None) -> Iterator[Any]:
    """A ``distributed.Client``: of the scheduler at ``scheduler`` (``tcp://HOST:PORT``), else
    of a local cluster of ``workers`` single-threaded processes bound to 127.0.0.1 (closed on
    the way out, Ctrl-C included). Raises :class:`uwcover.errors.InputError` (``--scheduler``,
    with the address) when no scheduler answers within :data:`CONNECT_TIMEOUT_S`,
    ``uwcover.errors.MissingExtra`` without ``dask.distributed``."""
    distributed = _distributed()
    if scheduler:
        try:
            client = distributed.Client(scheduler, timeout=CONNECT_TIMEOUT_S, set_as_default=False)
        except (OSError, TimeoutError, ValueError) as err:
            first = str(err).splitlines()[0] if str(err) else ""
            raise InputError("--scheduler", "", f"no Dask scheduler answered at {scheduler} within "
                             f"{CONNECT_TIMEOUT_S} s ({type(err).__name__}: {first})") from None
        try:
            yield client
        finally:
            _close(client)
        return
    if not (isinstance(workers, int) and workers >= 1):
        raise ValueError(f"workers must be a whole number >= 1, got {workers!r}")
    local = None
    try:
        local = _local_cluster(distributed, workers)
        client = distributed.Client(local, set_as_default=False)
        try:
            yield client
        finally:
            _close(client)
    finally:
        if local is not None:
            _close(local)


def _local_cluster(distributed, workers: int):
    import dask

    pre = {**dask.config.get("distributed.nanny.pre-spawn-environ", {}), **ONE_THREAD}
    saved = {k: os.environ.get(k) for k in ONE_THREAD}
    os.environ.update(ONE_THREAD)
    # The worker processes inherit SIGINT ignored: a terminal's Ctrl-C reaches the whole
    # process group, and only this process should answer it (it closes the cluster).
    handler = signal.getsignal(signal.SIGINT) if _main_thread() else None
    if handler is not None:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        with dask.config.set({"distributed.nanny.pre-spawn-environ": pre}):
            return distributed.LocalCluster(
                n_workers=workers, threads_per_worker=1, processes=True, host="127.0.0.1",
                dashboard_address=None, silence_logs=logging.ERROR, env=dict(ONE_THREAD),
                scheduler_kwargs={"dashboard_address": "127.0.0.1:0"})
    finally:
        if handler is not None:
            signal.signal(signal.SIGINT, handler)
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def _main_thread() -> bool:
    import threading

    return threading.current_thread() is threading.main_thread()


def _close(thing) -> None:
    # Closing after an interrupt cancels Dask's pending calls, each logged with a traceback
    # about Dask's own shutdown: nothing a user can act on.
    for name in ("distributed", "asyncio", "tornado"):
        logging.getLogger(name).setLevel(logging.CRITICAL)
    with contextlib.suppress(BaseException):
        thing.close()


def map_slabs(client, inputs, parts: list[tuple[int, int]],
              progress: Callable[[str, float], None]) -> Iterator[Any]:
    """Run :func:`verify.blocks.scan_slab` on ``client``'s workers for each x range of
    ``parts``; yield the results in slab order, as soon as each and those before it are
    done. ``progress("slabs", fraction done)`` as each finishes. Tasks still out when the
    caller stops (an error, Ctrl-C) are cancelled."""
    from distributed import as_completed

    from uwcover_verify.blocks import scan_slab

    token = uuid.uuid4().hex[:12]
    [shared] = client.scatter([inputs], broadcast=True, hash=False)
    futures = [client.submit(scan_slab, shared, x0, x1, key=f"verify-slab-{token}-{b}", pure=False)
               for b, (x0, x1) in enumerate(parts)]
    order = {f.key: b for b, f in enumerate(futures)}
    ready: dict[int, Any] = {}
    nxt = done = 0
    progress("slabs", 0.0)
    try:
        for future, result in as_completed(futures, loop=client.loop, with_results=True):
            ready[order[future.key]] = result
            future.release()
            done += 1
            progress("slabs", done / len(parts))
            while nxt in ready:
                yield ready.pop(nxt)
                nxt += 1
    finally:
        with contextlib.suppress(BaseException):
            client.cancel(futures + [shared])
