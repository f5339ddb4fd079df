"""``uwcover plot``: draw a deployment file to a PNG."""
from __future__ import annotations

import argparse
from pathlib import Path

from uwcover.errors import InputError, echo, path_arg


def add_parser(sub) -> None:
    plot = sub.add_parser("plot", help="draw a deployment to a PNG (the seven-panel figure)",
                          description="Draw a deployment file as the seven-panel figure (PNG, "
                          "1800 x 1550 pixels): (a) the final configuration in 3D, (b) the top view "
                          "and (c) the side view, (d) the robots' paths by ship, (e) coverage "
                          "against robots placed, (f) localization error by hop count, (g) the "
                          "run's figures and, with --verdict, every check and the holes it found.")
    plot.add_argument("deployment", type=path_arg)
    plot.add_argument("-o", "--output", type=path_arg, required=True, help="PNG file ('-': stdout)")
    plot.add_argument("--scene", type=path_arg, help="overrides the scene the deployment names")
    plot.add_argument("--verdict", type=path_arg, help="a verdict.json of this deployment: draw its holes, "
                      "line-of-sight holes, verified coverage and checks")
    plot.set_defaults(func=_plot)


def _plot(args: argparse.Namespace) -> int:
    from uwcover import deployment as deployment_io
    from uwcover.files import STDOUT, check_target, referenced_files, refuse_inputs, write_with
    from uwcover.pipeline import load
    from uwcover.sinks.figure import plot_deployment

    check_target(args.output, "-o")
    dep = deployment_io.read(args.deployment)
    from uwcover.cli import scene_path as named

    scene_path = named(args.scene) if args.scene else (Path(dep.scene) if dep.scene else None)
    if scene_path is None:
        raise InputError(args.deployment, "scene", "the deployment names no scene; pass --scene")
    if not args.scene:  # a path inside the file: stat it, never open a FIFO or a device
        from uwcover_verify.cli import named_scene_file

        named_scene_file(args.deployment, scene_path)
    scene = load(scene_path)
    verdict = _read_verdict(args.verdict) if args.verdict is not None else None
    inputs = [args.deployment, scene_path, *referenced_files(scene).values()]
    refuse_inputs(args.output, inputs + ([args.verdict] if args.verdict else []), "-o")
    write_with(args.output, lambda tmp: plot_deployment(dep, scene, tmp, verdict=verdict), suffix=".png")
    if str(args.output) != STDOUT:
        echo(f"wrote {args.output}")
    return 0


def _read_verdict(path: Path) -> dict:
    """A verdict file (``uwcover.verdict/1``) as its JSON; :class:`InputError` when it is not one."""
    import json

    try:
        data = json.loads(Path(path).read_text(encoding="utf-8"))
    except OSError as err:
        raise InputError(path, "", f"cannot read verdict file: {err.strerror or err}") from None
    except (UnicodeDecodeError, json.JSONDecodeError, RecursionError) as err:
        raise InputError(path, "", f"not valid JSON: {err}") from None
    if not isinstance(data, dict) or data.get("schema") != "uwcover.verdict/1" or not isinstance(data.get("checks"), dict):
        raise InputError(path, "schema", "not a verdict file (schema uwcover.verdict/1 with checks)")
    return data
