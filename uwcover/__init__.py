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
from typing import TYPE_CHECKING, Any

from uwcover._version import __version__

if TYPE_CHECKING:  # for the annotations only: nothing is imported at run time
    from collections.abc import Callable

    from matplotlib.figure import Figure

    from uwcover.deployment import Deployment
    from uwcover.pipeline import RunResult
    from uwcover.scene import Scene
    from uwcover_verify.verdict import Verdict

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


# Any: the lazy names are of many kinds (functions, classes, a module), looked up by a name
# known only at run time; no annotation can tie each name to its own type.
def __getattr__(name: str) -> Any:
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


def verify(deployment: Deployment, scene: Scene, **options: Any) -> Verdict:
    """Verify ``deployment`` in ``scene`` with the independent verifier; ``options`` are
    :func:`verify.check`'s (``resolution`` [m], ``los``, ``certify_eps``, ...). -> Verdict."""
    check: Callable[..., Verdict] = importlib.import_module("verify").check
    return check(deployment, scene, **options)


def figure(result: RunResult | Deployment, scene: Scene | None = None, *,
           verdict: Verdict | dict[str, Any] | None = None) -> Figure:
    """The seven-panel figure (a matplotlib ``Figure``: configuration in 3D, top and side
    views, paths, coverage, localization error, the checks) of a :class:`RunResult`, or of a
    deployment with its ``scene`` (and optionally its ``verdict``). It displays inline in a
    notebook, pyplot or not; ``fig.savefig("run.png")`` writes it."""
    draw: Callable[..., Figure] = importlib.import_module("uwcover.sinks.figure").figure
    if hasattr(result, "deployment"):
        # hasattr() tells a run from a deployment here, but mypy does not narrow a union by
        # hasattr() to the item that declares the attribute: result is a RunResult.
        return draw(result.deployment, result.scene,
                    verdict=result.verdict if verdict is None else verdict)  # type: ignore[union-attr]
    if scene is None:
        raise ValueError("figure(deployment, scene): give the scene the deployment was made in")
    return draw(result, scene, verdict=verdict)
