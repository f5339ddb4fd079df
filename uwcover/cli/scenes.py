"""``uwcover scenes``: the scenes that ship with uwcover, one line each; ``uwcover scenes NAME``
prints the path of one (``uwcover run "$(uwcover scenes paper)"``)."""
from __future__ import annotations

import argparse
import sys


def add_parser(sub) -> None:
    scenes = sub.add_parser("scenes", help="list the bundled scenes, or print the path of one",
                            description="List the scenes that ship with uwcover (name and what it "
                            "is, one line each), or print the path of the scene NAME.")
    scenes.add_argument("name", nargs="?", help="print this scene's path")
    scenes.add_argument("--paths", action="store_true", help="list each scene's path too")
    scenes.set_defaults(func=_scenes)


def _scenes(args: argparse.Namespace) -> int:
    from uwcover import bundled

    if args.name is not None:
        try:
            print(bundled.resolve(args.name))
        except LookupError as err:
            print(f"uwcover: {err}", file=sys.stderr)
            return 2
        return 0
    names = bundled.names()
    width = max((len(n) for n in names), default=0)
    for name in names:
        line = f"{name:<{width}}  {bundled.summary(name)}"
        if args.paths:
            line += f"  ({bundled.resolve(name)})"
        print(line.rstrip())
    return 0
