"""The one place Open3D is imported, on first use.

Open3D's wheels link against ``libusb-1.0`` and fail at import on machines without it. When
the system has none, load the copy shipped by the ``libusb-package`` wheel into the global
symbol table first. Everyone imports Open3D as ``from uwcover.geometry._open3d import o3d``;
``o3d`` loads Open3D (about a second) the first time one of its attributes is read, so a run
that casts no ray (a scene without obstacles) never pays for it.
"""
from __future__ import annotations

import ctypes
import ctypes.util
import importlib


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
    """The ``open3d`` module, imported now if it is not yet."""
    module = _Open3D.module
    if module is None:
        _preload_libusb()
        try:
            module = importlib.import_module("open3d")
        except ModuleNotFoundError as err:  # Open3D is an extra: two builds share one folder
            if err.name != "open3d":
                raise
            raise ModuleNotFoundError("uwcover needs Open3D: pip install 'uwcover[cpu]' (open3d-cpu where "
                                      "it exists) or 'uwcover[open3d]', or install either build yourself",
                                      name="open3d") from None
        _Open3D.module = module
    return module


class _Open3D:
    """Stands for the ``open3d`` module; the first attribute read imports it."""

    module = None

    def __getattr__(self, name: str):
        return getattr(load(), name)

    def __repr__(self) -> str:
        return "<open3d, not imported yet>" if _Open3D.module is None else repr(_Open3D.module)


o3d = _Open3D()

__all__ = ["load", "o3d"]
