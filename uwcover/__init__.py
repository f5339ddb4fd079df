"""uwcover: build 3D underwater sensor networks without sensing holes, and check them.

The deployment engine is the paper's Algorithm 1 (Kim, Appl. Sci. 2021, 11, 4293); the
independent verifier lives in the sibling package :mod:`verify`. The public face, for a
notebook or a script::

    import uwcover
    scene = uwcover.load_scene("paper").with_(seed=7, policy="random")  # a bundled name, or a path
    result = uwcover.deploy(scene, record="out.rrd")
    result.deployment.positions(), result.verdict.passed
    fig = uwcover.figure(result)           # displays inline in a notebook
    uwcover.show("out.rrd")                # the recording in Rerun's viewer, inside the notebook
    uwcover.bundled.names()                # the scenes that ship with uwcover

Everything is imported on first use, so ``import uwcover`` (and ``import verify``) stay cheap;
``dir(uwcover)`` lists every public name all the same (tab completion).
"""
from __future__ import annotations

import importlib

from uwcover._version import __version__

#: Public name -> (module, attribute), imported when first asked for.
_LAZY = {
    "load_scene": ("uwcover.pipeline", "load"),
    "deploy": ("uwcover.pipeline", "deploy"),
    "write_outputs": ("uwcover.pipeline", "write_outputs"),
    "RunResult": ("uwcover.pipeline", "RunResult"),
    "parse_scene": ("uwcover.scene", "parse_scene"),
    "Scene": ("uwcover.scene", "Scene"),
    "Deployment": ("uwcover.deployment", "Deployment"),
    "read_deployment": ("uwcover.deployment", "read"),
    "write_deployment": ("uwcover.deployment", "write"),
    "InputError": ("uwcover.errors", "InputError"),
    "Engine": ("uwcover.sim.engine", "Engine"),
    "Recorder": ("uwcover.sinks.recording", "Recorder"),
    "show": ("uwcover.sinks.notebook", "show"),
}

#: Submodules reachable as attributes without their own import (``uwcover.bundled.names()``).
_SUBMODULES = ("bundled",)

__all__ = ["__version__", "figure", "verify", *_LAZY, *_SUBMODULES]


def __getattr__(name: str):
    if name in _LAZY:
        module, attr = _LAZY[name]
        value = getattr(importlib.import_module(module), attr)
        globals()[name] = value
        return value
    if name in _SUBMODULES:
        return importlib.import_module(f"{__name__}.{name}")  # the import binds it here too
    raise AttributeError(f"module 'uwcover' has no attribute {name!r}")


def __dir__() -> list[str]:
    # The lazy names are not in globals() until used: without this, tab completion is empty.
    return sorted(set(globals()) | set(__all__))


def verify(deployment, scene, **options):
    """Verify ``deployment`` in ``scene`` with the independent verifier; ``options`` are
    :func:`verify.check`'s (``resolution`` [m], ``los``, ``certify_eps``, ...). -> Verdict."""
    return importlib.import_module("verify").check(deployment, scene, **options)


def figure(result, scene=None, *, verdict=None):
    """The seven-panel figure (a matplotlib ``Figure``: configuration in 3D, top and side
    views, paths, coverage, localization error, the checks) of a :class:`RunResult`, or of a
    deployment with its ``scene`` (and optionally its ``verdict``). It displays inline in a
    notebook, pyplot or not; ``fig.savefig("run.png")`` writes it."""
    draw = importlib.import_module("uwcover.sinks.figure").figure
    if hasattr(result, "deployment"):
        return draw(result.deployment, result.scene, verdict=result.verdict if verdict is None else verdict)
    if scene is None:
        raise ValueError("figure(deployment, scene): give the scene the deployment was made in")
    return draw(result, scene, verdict=verdict)
