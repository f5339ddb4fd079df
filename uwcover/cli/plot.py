"""``uwcover plot``: draw a deployment file to a PNG."""
from __future__ import annotations

import argparse
from pathlib import Path

from uwcover.errors import InputError


def add_parser(sub) -> None:
    plot = sub.add_parser("plot", help="draw a deployment to a PNG",
                          description="Draw a deployment file as the four-panel figure (PNG).")
    plot.add_argument("deployment", type=Path)
    plot.add_argument("-o", "--output", type=Path, required=True, help="PNG file ('-': stdout)")
    plot.add_argument("--scene", type=Path, help="overrides the scene the deployment names")
    plot.set_defaults(func=_plot)


def _plot(args: argparse.Namespace) -> int:
    from uwcover import deployment as deployment_io
    from uwcover.files import STDOUT, check_target, referenced_files, refuse_inputs, write_with
    from uwcover.pipeline import load
    from uwcover.sinks.figure import plot_deployment

    check_target(args.output, "-o")
    dep = deployment_io.read(args.deployment)
    scene_path = args.scene or (Path(dep.scene) if dep.scene else None)
    if scene_path is None:
        raise InputError(args.deployment, "scene", "the deployment names no scene; pass --scene")
    scene = load(scene_path)
    refuse_inputs(args.output, [args.deployment, scene_path, *referenced_files(scene).values()], "-o")
    write_with(args.output, lambda tmp: plot_deployment(dep, scene, tmp), suffix=".png")
    if str(args.output) != STDOUT:
        print(f"wrote {args.output}")
    return 0
