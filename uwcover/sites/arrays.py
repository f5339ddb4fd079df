"""NumPy seabed grids: a ``.npy`` array or a ``.npz`` archive's array, used as it is (the
scene gives ``cell`` and ``origin``). Any suffix that is not a raster's is read this way, as
before rasters were read, so existing scenes load the same."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from uwcover.errors import InputError
from uwcover.scene.model import ARRAY_SUFFIXES, RASTER_SUFFIXES
from uwcover.sites.grid import MAX_CELLS, Where


def read_array(path: Path, key: str | None, w: Where) -> np.ndarray:
    """A ``.npy`` array or a ``.npz`` archive's array ``key`` as ``(nx, ny) float64`` [m].

    The array is used as it is: ``depth[i, j]`` with i along x; it must be real, finite and at
    least 2 x 2 (negative depths are land above the sea, kept as given).
    """
    fname = path.name
    try:
        with open(path, "rb") as fh:
            if fh.read(len(np.lib.format.MAGIC_PREFIX)) == np.lib.format.MAGIC_PREFIX:
                fh.seek(0)
                _check_header(fh, fname, w)
            fh.seek(0)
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
                    member = name if name in loaded.zip.namelist() else f"{name}.npy"
                    with loaded.zip.open(member) as entry:
                        _check_header(entry, fname, w, name)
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


def _check_header(fh, fname: str, w: Where, name: str | None = None) -> None:
    """Refuse, from the ``.npy`` header alone, an array too large to hold: more than
    :data:`~uwcover.sites.grid.MAX_CELLS` cells, or not 2-D. ``np.load`` would first allocate
    what the header claims (a header saying 100000 x 100000 asks for 74.5 GiB), whatever the
    file holds. A header NumPy cannot read is left to ``np.load``'s own error."""
    fmt = np.lib.format
    try:
        version = fmt.read_magic(fh)
        if version == (1, 0):
            shape, _, dtype = fmt.read_array_header_1_0(fh)
        elif version == (2, 0):
            shape, _, dtype = fmt.read_array_header_2_0(fh)
        else:
            return
    except (ValueError, OSError, SyntaxError, TypeError):
        return
    what = f"{fname}[{name!r}]" if name is not None else fname
    cells = 1
    for n in shape:
        cells *= int(n)
    if cells > MAX_CELLS:
        dims = " x ".join(f"{int(n):,}" for n in shape)
        raise w.fail("file", f"{what} holds a {dims} array ({cells:,} cells, "
                     f"{cells * dtype.itemsize / 2**30:,.1f} GiB); the limit is {MAX_CELLS:,} cells "
                     "(crop or resample the grid)")
    if len(shape) != 2:
        raise w.fail("file", f"depth grid must be 2-D and at least 2 x 2, got shape {tuple(shape)}")


def _suffix_hint(path: Path) -> str:
    if path.suffix.lower() in ARRAY_SUFFIXES:
        return ""
    return (f" (a grid file is {', '.join(ARRAY_SUFFIXES + RASTER_SUFFIXES)}; "
            f"{path.suffix or 'no suffix'} is read as NumPy)")
