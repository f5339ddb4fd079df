"""``uwcover scenes``: the scenes that ship with uwcover, one line each; ``uwcover scenes NAME``
prints the path of one (``uwcover run "$(uwcover scenes paper)"``)."""
from __future__ import annotations

import argparse
import shutil
import sys
import textwrap


def add_parser(sub) -> None:
    scenes = sub.add_parser("scenes", help="list the bundled scenes, or print the path of one",
                            description="List the scenes that ship with uwcover (its name and the "
                            "first sentence of what it is, one line each), or print the path of "
                            "the scene NAME.")
    scenes.add_argument("name", nargs="?", help="print this scene's path")
    scenes.add_argument("--paths", action="store_true", help="list each scene's path too")
    scenes.set_defaults(func=_scenes)


def _scenes(args: argparse.Namespace) -> int:
    from uwcover import bundled
    from uwcover.errors import echo

    if args.name is not None:
        try:
            echo(bundled.resolve(args.name))
        except LookupError as err:
            print(f"uwcover: {err}", file=sys.stderr)
            return 2
        return 0
    names = bundled.names()
    width = max((len(n) for n in names), default=0)
    # One line a scene for a pipe (grep, cut); on a terminal the sentence wraps at its width,
    # under itself, never cut.
    columns = shutil.get_terminal_size().columns if sys.stdout.isatty() else 0
    for name in names:
        line = f"{name:<{width}}  {bundled.description(name)}"
        if args.paths:
            line += f"  ({bundled.resolve(name)})"
        if columns > width + 20:
            line = textwrap.fill(line, columns - 1, subsequent_indent=" " * (width + 2),
                                 break_on_hyphens=False, break_long_words=False)
        echo(line.rstrip())
    return 0
