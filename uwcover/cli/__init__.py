"""The ``uwcover`` command: run, verify, estimate, stats, plot.

Argument parsing and printing only; the work is done by :mod:`uwcover.pipeline` and
:mod:`uwcover.analysis`. One module per command, each with ``add_parser(sub)``.

Exit status: 0 success (and, for ``verify`` and ``run``, every check passed), 1 a check
failed, 2 bad input (one line on stderr naming the file, the key and the problem).
"""
from __future__ import annotations

import argparse
import os
import sys

from uwcover._version import __version__
from uwcover.errors import InputError

EXIT_OK, EXIT_FAILED, EXIT_INPUT = 0, 1, 2


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] == "verify":  # the verifier owns its own flags
        from verify.cli import main as verify_main

        return verify_main(argv[1:])
    args = parser().parse_args(argv)
    try:
        return args.func(args)
    except InputError as err:
        print(f"uwcover: {err}", file=sys.stderr)
        return EXIT_INPUT
    except BrokenPipeError:  # the reader left (| head): stop quietly, as other tools do
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_FAILED


def parser() -> argparse.ArgumentParser:
    from uwcover.cli import analysis, plot, run, sweep

    p = argparse.ArgumentParser(prog="uwcover", description=__doc__.splitlines()[0])
    p.add_argument("--version", action="version", version=f"uwcover {__version__}")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")
    run.add_parser(sub)
    sub.add_parser("verify", help="check a deployment (see: uwcover verify --help)")
    analysis.add_parsers(sub)
    plot.add_parser(sub)
    sweep.add_parser(sub)
    return p
