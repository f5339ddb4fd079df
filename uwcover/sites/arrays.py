"""NumPy seabed grids: a ``.npy`` array or a ``.npz`` archive's array, used as it is (the
scene gives ``cell`` and ``origin``). Any suffix that is not a raster's is read this way, as
before rasters were read, so existing scenes load the same."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from uwcover.errors import InputError
from uwcover.scene.model import ARRAY_SUFFIXES, RASTER_SUFFIXES
from uwcover.sites.grid import Where


def read_array(path: Path, key: str | None, w: Where) -> np.ndarray:
    """A ``.npy`` array or a ``.npz`` archive's array ``key`` as ``(nx, ny) float64`` [m].

    The array is used as it is: ``depth[i, j]`` with i along x; it must be real, finite and at
    least 2 x 2 (negative depths are land above the sea, kept as given).
    """
    fname = path.name
    try:
        with open(path, "rb") as fh:
            loaded = np.load(fh, allow_pickle=False)
            if isinstance(loaded, np.lib.npyio.NpzFile):
                with loaded:
                    names = list(loaded.files)
                    if not names:
                        raise w.fail("file", f"{fname} holds no arrays")
                    if key is not None:
                        if key not in names:
                            raise w.fail("key", f"{fname} holds no array named {key!r}; it "
                                         f"holds {', '.join(names)}")
                        name = key
                    elif len(names) == 1:
                        name = names[0]
                    else:
                        raise w.fail("key", f"missing: {fname} holds {', '.join(names)}; name "
                                     "the depth grid with key")
                    grid = loaded[name]
            else:
                if key is not None:
                    raise w.fail("key", f"{fname} is a single .npy array, not a .npz archive "
                                 "with named arrays")
                grid = loaded
    except InputError:
        raise
    except ValueError as err:
        if "pickle" in str(err):  # NumPy's words for "no valid .npy header" and object arrays
            problem = "is not a NumPy .npy/.npz array of numbers"
        else:
            problem = f"cannot be read as .npy/.npz: {err}"
        raise w.fail("file", f"{fname} {problem}{_suffix_hint(path)}") from None
    except Exception as err:  # zip and format errors come in many types
        raise w.fail("file", f"cannot read {fname} as .npy/.npz: {err}{_suffix_hint(path)}") from None
    if not isinstance(grid, np.ndarray):
        raise w.fail("file", f"{fname} holds no array")
    if grid.dtype.kind not in "iuf":  # complex, bool, strings, records are no depths
        raise w.fail("file", f"depth grid must hold real numbers, got dtype {grid.dtype}")
    if grid.ndim != 2 or min(grid.shape) < 2:
        raise w.fail("file", f"depth grid must be 2-D and at least 2 x 2, got shape {grid.shape}")
    grid = np.asarray(grid, dtype=float)
    bad = np.argwhere(~np.isfinite(grid))
    if len(bad):
        i, j = bad[0]
        raise w.fail("file", f"depth grid must hold finite numbers; [{i}, {j}] is {grid[i, j]} "
                     f"({len(bad)} such cells)")
    return grid


def _suffix_hint(path: Path) -> str:
    if path.suffix.lower() in ARRAY_SUFFIXES:
        return ""
    return (f" (a grid file is {', '.join(ARRAY_SUFFIXES + RASTER_SUFFIXES)}; "
            f"{path.suffix or 'no suffix'} is read as NumPy)")
