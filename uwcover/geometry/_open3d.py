"""The one place Open3D is imported.

Open3D's wheels link against ``libusb-1.0`` and fail at import on machines without it. When
the system has none, load the copy shipped by the ``libusb-package`` wheel into the global
symbol table first. Everyone imports Open3D as ``from uwcover.geometry._open3d import o3d``.
"""
from __future__ import annotations

import ctypes
import ctypes.util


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


_preload_libusb()

try:
    import open3d as o3d  # noqa: E402
except ModuleNotFoundError as err:  # Open3D is an extra: two builds share one folder
    if err.name != "open3d":
        raise
    raise ModuleNotFoundError("uwcover needs Open3D: pip install 'uwcover[cpu]' (open3d-cpu where it "
                              "exists) or 'uwcover[open3d]', or install either build yourself",
                              name="open3d") from None

__all__ = ["o3d"]
