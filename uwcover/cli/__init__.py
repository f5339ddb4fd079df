"""The ``uwcover`` command: run, verify, estimate, stats, plot, sweep, report, site.

Argument parsing and printing only; the work is done by :mod:`uwcover.pipeline` and
:mod:`uwcover.analysis`. One module per command, each with ``add_parser(sub)``.

Exit status, every command: 0 success (and, for ``verify`` and ``run``, every check passed),
1 a check failed, 2 bad input or an output that cannot be written (one line on stderr naming
the file, the key and the problem), 3 an internal error (one line, and the file in the temp
folder that holds the traceback), 130 interrupted (Ctrl-C), 143 terminated (SIGTERM: the
same cleanup), 141 stdout closed by its reader (``| head``: the work still finishes, what
it would print is dropped). Usage errors are one line (``uwcover run: error: ... (try
'uwcover run --help')``). Never a bare traceback: :func:`guard` is the one place that
decides.

Every command takes ``-q`` (nothing but errors) and ``-v`` (log lines through
:mod:`logging`), and draws its long steps as progress bars on a terminal's stderr
(:mod:`uwcover.errors`: :func:`~uwcover.errors.setup_output`,
:func:`~uwcover.errors.progress_bar`). ``--print-completion bash|zsh`` prints the shell's
completion script (shtab). The environment gives defaults: ``UWCOVER_SCHEDULER`` the Dask
scheduler of sweep, estimate and stats, ``UWCOVER_OUT`` the folder runs are written under.
"""
from __future__ import annotations

import argparse
import importlib.util
import sys
from pathlib import Path
from typing import Callable

from uwcover._version import __version__
from uwcover.errors import InputError

EXIT_OK, EXIT_FAILED, EXIT_INPUT, EXIT_INTERNAL, EXIT_INTERRUPTED = 0, 1, 2, 3, 130


def guard(work: Callable[[], int], prog: str = "uwcover", *, last: bool = False) -> int:
    """``work()``'s exit status, with every way out mapped to the exit codes above: bad input
    (:class:`~uwcover.errors.InputError`, :class:`RecursionError`, :class:`MemoryError`, a
    missing optional dependency) 2, Ctrl-C 130 and SIGTERM 143 (no traceback), a closed
    stdout 141 (quietly), an unexpected error 3 with its traceback saved to a file.

    ``last``: the process ends after this call (the command line of the process itself): SIGTERM
    is raised as :class:`~uwcover.errors.Terminated` during the work, stdout survives its
    reader leaving (:class:`~uwcover.errors.QuietStdout`), and a Ctrl-C after the work ends the
    process quietly (:func:`~uwcover.errors.settle_late_interrupts`)."""
    from uwcover.errors import (EXIT_PIPE, MissingExtra, interrupt_status, quiet_stdout, say,
                                settle_late_interrupts, stdout_lost, take_signals)
    from uwcover.files import OutputError, save_traceback

    settle = settle_late_interrupts if last else (lambda: None)
    try:
        try:
            if last:
                take_signals()
                quiet_stdout()
            status = work()
            return EXIT_PIPE if stdout_lost() else status
        finally:  # however the work ends; an interrupt before this settles is caught just below
            settle()
    except KeyboardInterrupt as err:  # Ctrl-C, and SIGTERM (Terminated)
        settle()
        code, word = interrupt_status(err)
        say(f"\n{prog}: {word}")
        return code
    except (InputError, OutputError) as err:
        say(f"{prog}: {err}")
        return EXIT_INPUT
    except MissingExtra as err:
        say(f"{prog}: {err}")
        return EXIT_INPUT
    except BrokenPipeError:  # the reader left (| head) while bytes went to stdout's buffer
        stdout_lost()
        return EXIT_PIPE
    except MemoryError:
        say(f"{prog}: out of memory: the input is too large for this machine (see the limits in "
            "scenes/README.md)")
        return EXIT_INPUT
    except SystemExit:
        raise
    except BaseException as err:  # noqa: BLE001 - the one place that turns a bug into exit 3
        where = save_traceback()
        text = str(err).splitlines()[0][:300] if str(err) else ""
        say(f"{prog}: internal error: {type(err).__name__}: {text} (traceback in {where})")
        return EXIT_INTERNAL


def main(argv: list[str] | None = None) -> int:
    last = argv is None  # the process's own command line: the program ends after this call
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] == "verify":  # the verifier owns its own flags (and its own guard)
        from uwcover_verify.cli import main as verify_main

        return verify_main(argv[1:], prog="uwcover verify", last=last)

    def work() -> int:
        from uwcover.errors import setup_output

        try:
            args = parser(completion="--print-completion" in argv).parse_args(argv)
        except SystemExit as exit_:  # --help, --version (0) or a usage error (2), printed
            return exit_.code if isinstance(exit_.code, int) else EXIT_INPUT
        setup_output(args.quiet, args.verbose, prog=f"uwcover {args.command}")
        return args.func(args)

    return guard(work, last=last)


def scene_path(arg: str | Path) -> Path:
    """A scene argument as a path, by the rule ``uwcover.load_scene`` follows too
    (:func:`uwcover.scene.load.scene_path`: the file, else the bundled scene of that name).
    Raises :class:`InputError` when it is neither."""
    from uwcover.scene.load import scene_path as resolve

    return resolve(arg)


#: The environment's defaults, and the flags they stand for (``uwcover --help`` lists them).
ENV_SCHEDULER, ENV_OUT = "UWCOVER_SCHEDULER", "UWCOVER_OUT"

EPILOG = f"""\
Every command takes -q (nothing but errors) and -v (log lines on stderr); progress bars
are drawn on stderr when it is a terminal. Run "uwcover COMMAND --help" for a command's flags.

environment:
  {ENV_SCHEDULER}   default --scheduler of sweep, estimate and stats (tcp://HOST:PORT), when
                      neither --scheduler nor --workers is given
  {ENV_OUT}         the output root: run writes to $UWCOVER_OUT/<scene name> when --out is not
                      given (default runs/<scene name>)

exit status: 0 success (every check passed), 1 a check failed, 2 bad input, 3 internal error,
130 interrupted, 143 terminated, 141 stdout closed by its reader.
shell completion: eval "$(uwcover --print-completion bash)" (or zsh)."""


def env_default(name: str) -> str | None:
    """The environment variable ``name``, or ``None`` when it is unset or blank."""
    import os

    value = os.environ.get(name, "").strip()
    return value or None


def parser(*, completion: bool = False) -> argparse.ArgumentParser:
    """``uwcover``'s parser; ``completion``: with the verifier's flags under ``verify``, for
    ``--print-completion`` (they cost the verifier's import, which ``--help`` need not pay)."""
    from uwcover.cli import analysis, plot, run, site, sweep

    from uwcover.errors import OneLineParser, add_output_flags

    p = OneLineParser(prog="uwcover", description="uwcover: build 3D underwater sensor networks "
                      "without sensing holes (Algorithm 1 of Kim, Appl. Sci. 2021), and check them "
                      "with an independent verifier.", epilog=EPILOG,
                      formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--version", action="version", version=f"uwcover {__version__}")
    _completion(p)
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")
    run.add_parser(sub)
    _verify_placeholder(sub, completion)
    analysis.add_parsers(sub)
    plot.add_parser(sub)
    sweep.add_parser(sub)
    site.add_parser(sub)
    if importlib.util.find_spec("uwcover.cli.scenes") is not None:
        from uwcover.cli import scenes

        scenes.add_parser(sub)
    for name, command in sub.choices.items():
        if name != "verify":  # the verifier's own parser has them
            add_output_flags(command)
    return p


def _verify_placeholder(sub, completion: bool) -> None:
    """``uwcover verify`` runs the verifier's own command line (:func:`main` hands it the
    arguments); for ``--print-completion`` its flags are copied here."""
    help = "check a deployment (see: uwcover verify --help)"
    if not completion:
        sub.add_parser("verify", help=help)
        return
    from uwcover_verify.cli import parser as verify_parser

    sub.add_parser("verify", help=help, parents=[verify_parser("uwcover verify", add_help=False)],
                   add_help=False)


def _completion(p: argparse.ArgumentParser) -> None:
    """``--print-completion bash|zsh|tcsh``: the shell's completion script for every command
    and flag (shtab), e.g. ``eval "$(uwcover --print-completion bash)"``."""
    try:
        import shtab
    except ImportError:  # an install without it: no completion, every command still works
        return
    shtab.add_argument_to(p, ["--print-completion"], help="print the shell's completion script "
                          "and exit")
