"""``uwcover sweep``: every combination of a sweep file's axes, one task each, on a Dask
cluster (a local one by default), rows streamed to Parquet; ``--resume`` continues it.

Also the guard the study commands share: exit 130 on Ctrl-C (no traceback), 3 on an
internal error (a short message; the traceback saved to a file).
"""
from __future__ import annotations

import argparse
import functools
import sys
from pathlib import Path

from uwcover.errors import InputError, path_arg

EXIT_INTERRUPTED, EXIT_INTERNAL = 130, 3


def add_parser(sub) -> None:
    p = sub.add_parser("sweep", help="run every combination of a sweep file's axes, results to Parquet",
                       description="Run every combination of a sweep file's axes (one task each) "
                       "on a Dask cluster and stream one row per task to a Parquet file.")
    p.add_argument("sweep", type=path_arg, help="sweep TOML file")
    p.add_argument("--out", type=path_arg, required=True, help="results file (Parquet)")
    add_cluster_flags(p, default="a local cluster of one worker per core")
    p.add_argument("--resume", action="store_true",
                   help="continue an interrupted sweep: skip the tasks whose rows --out already has")
    p.set_defaults(func=guarded(_sweep))


def add_cluster_flags(p, default: str) -> None:
    where = p.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, metavar="N",
                       help=f"worker processes of a local cluster, 0 for this process (default: {default})")
    where.add_argument("--scheduler", metavar="ADDR", help="a running Dask scheduler, tcp://HOST:PORT "
                       "(default: $UWCOVER_SCHEDULER when set and --workers is not given)")


def where(args: argparse.Namespace, *, default_local: bool):
    import logging

    from uwcover.sweep.execute import executor

    if args.workers is not None and args.workers < 0:
        raise InputError("--workers", "", f"must be >= 0, got {args.workers}")
    address = scheduler(args)
    found = executor(args.workers, address, default_local=default_local)
    logging.getLogger(__name__).info("tasks run on %s", f"the scheduler {address}" if address else
                                     type(found).__name__)
    return found


def scheduler(args: argparse.Namespace) -> str | None:
    """``--scheduler``, else ``$UWCOVER_SCHEDULER`` unless ``--workers`` chose a local cluster."""
    from uwcover.cli import ENV_SCHEDULER, env_default

    if args.scheduler is not None or args.workers is not None:
        return args.scheduler
    return env_default(ENV_SCHEDULER)


def guarded(command):
    """``command(args)`` under the one guard of every command (:func:`uwcover.cli.guard`):
    Ctrl-C as exit 130, bad input as 2, an unexpected error as 3."""

    @functools.wraps(command)
    def run(args: argparse.Namespace) -> int:
        from uwcover.cli import guard

        return guard(lambda: command(args))

    return run


def refuse_overwriting_inputs(out: Path, *inputs: Path) -> None:
    for p in inputs:
        if Path(out).resolve() == Path(p).resolve():
            raise InputError(out, "", "is an input of this command; choose another --out")


def _sweep(args: argparse.Namespace) -> int:
    from uwcover.errors import echo, progress_bar
    from uwcover.sweep.execute import run_tasks
    from uwcover.sweep.spec import load_sweep
    from uwcover.sweep.store import ResultStore

    sweep = load_sweep(args.sweep)
    refuse_overwriting_inputs(args.out, args.sweep, *sweep.scenes)
    store = ResultStore(args.out, resume=args.resume, metadata={"sweep_toml": sweep.text})
    done = store.done_keys() if args.resume else set()
    todo = [t for t in sweep.tasks if t["key"] not in done]
    skipped = len(sweep.tasks) - len(todo)
    executor = None
    failed = 0
    try:
        if todo:
            executor = where(args, default_local=True)
        echo(f"sweep {sweep.name}: {len(sweep.tasks)} tasks"
             + (f", {skipped} done already, {len(todo)} to run" if args.resume else ""), file=sys.stderr)
        if todo:
            def on_rows(rows: list[dict]) -> None:
                nonlocal failed
                store.write(rows)
                failed += sum(r.get("error") is not None for r in rows)

            with progress_bar("sweep: tasks", len(todo), counts=True) as bar:
                run_tasks(todo, executor, on_rows=on_rows, progress=bar.rows, collect=False)
    except KeyboardInterrupt:  # Ctrl-C or SIGTERM: the workers' tasks in flight are lost anyway
        if executor is not None:
            executor.close(now=True)
            executor = None
        raise
    finally:
        if executor is not None:
            executor.close()
    rows = store.finish()
    echo(f"wrote {args.out}: {rows} rows" + (f" ({failed} failed this time: see the error column)"
                                              if failed else ""))
    return 0
