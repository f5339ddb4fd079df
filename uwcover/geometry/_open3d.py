"""The one place Open3D is imported, on first use.

Open3D's wheels link against ``libusb-1.0`` and fail at import on machines without it. When
the system has none, load the copy shipped by the ``libusb-package`` wheel into the global
symbol table first. Everyone imports Open3D as ``from uwcover.geometry._open3d import o3d``;
``o3d`` loads Open3D (about a second) the first time one of its attributes is read, so a run
that casts no ray (a scene without obstacles) never pays for it. In a Jupyter kernel the
import prints no "WebVisualizer" banner (:func:`_no_web_visualizer`).
"""
from __future__ import annotations

import contextlib
import ctypes
import ctypes.util
import importlib
import os
import signal
import threading

from uwcover.errors import MissingExtra


def _preload_libusb() -> None:
    if ctypes.util.find_library("usb-1.0"):
        return
    try:
        import libusb_package
    except ImportError:  # pragma: no cover - a dependency of the project
        return
    path = libusb_package.get_library_path()
    if path is not None:
        ctypes.CDLL(str(path), mode=ctypes.RTLD_GLOBAL)


def load():
    """The ``open3d`` module, imported now if it is not yet. Raises
    :class:`~uwcover.errors.MissingExtra` (exit status 2) when Open3D is not installed."""
    module = _Open3D.module
    if module is None:
        _preload_libusb()
        try:
            with _signals_after(), _no_web_visualizer():
                module = importlib.import_module("open3d")
        except ModuleNotFoundError as err:  # Open3D is an extra: two builds share one folder
            if err.name != "open3d":
                raise
            raise MissingExtra('Open3D is not installed (the scene\'s obstacles need it): pip install '
                               '"uwcover[cpu]" (open3d-cpu where it exists) or "uwcover[open3d]"',
                               name="open3d") from None
        _Open3D.module = module
    return module


@contextlib.contextmanager
def _no_web_visualizer():
    """Open3D's import, in a Jupyter kernel, prints "Jupyter environment detected. Enabling
    Open3D WebVisualizer." and switches its window system to WebRTC; uwcover draws nothing
    with Open3D, so neither is wanted. Its own switch is the environment variable
    ``OPEN3D_DISABLE_WEB_VISUALIZER``, read once by that import: set for it, then put back
    (a value the user set is left alone)."""
    key = "OPEN3D_DISABLE_WEB_VISUALIZER"
    if key in os.environ:
        yield
        return
    os.environ[key] = "true"
    try:
        yield
    finally:
        os.environ.pop(key, None)


@contextlib.contextmanager
def _signals_after():
    """Hold Ctrl-C and SIGTERM while Open3D's extension initialises, then deliver them.

    An interrupt raised inside its module initialisation becomes ``ImportError:
    initialization failed`` (pybind11 turns any exception there into one), an internal
    error instead of exit 130, and leaves Open3D half-imported for good. The import takes
    about a second; the signal is raised as it ends. Only the main thread sets handlers;
    elsewhere the import runs as it is."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    held: list[int] = []
    saved = {}
    for sig in (signal.SIGINT, signal.SIGTERM):
        previous = signal.getsignal(sig)
        if previous in (signal.SIG_IGN, None):  # ignored (a Dask worker's SIGINT): leave it
            continue
        saved[sig] = previous
        signal.signal(sig, lambda signum, frame: held.append(signum))
    try:
        yield
    finally:
        for sig, previous in saved.items():
            signal.signal(sig, previous)
        for sig in held[:1]:
            handler = saved[sig]
            if callable(handler):
                handler(sig, None)  # raises KeyboardInterrupt (or Terminated) here
            elif handler == signal.SIG_DFL:
                signal.raise_signal(sig)


class _Open3D:
    """Stands for the ``open3d`` module; the first attribute read imports it."""

    module = None

    def __getattr__(self, name: str):
        return getattr(load(), name)

    def __repr__(self) -> str:
        return "<open3d, not imported yet>" if _Open3D.module is None else repr(_Open3D.module)


o3d = _Open3D()

__all__ = ["load", "o3d"]
