"""Rerun component columns made straight from numpy arrays, for ``RecordingStream.send_columns``.

An archetype's ``.columns(...)`` costs about half a millisecond a call in Python (validation,
conversion, partitioning); the recorder sends a few thousand chunks in a big run, so it builds
the Arrow arrays itself. Each column is one component (``"Points3D:positions"``, ...) with the
descriptor and the Arrow type that Rerun's own archetypes give it, read from them once, so the
rows are the ones ``.columns`` would make.

A column holds ``rows`` rows; ``lengths[i]`` instances in row i (one each when ``lengths`` is
None). Values: ``vec3`` ``(m, 3)`` float, ``strips`` ``(m, 2, 3)`` float (segments), the rest
``(m,)`` arrays or lists.
"""
from __future__ import annotations

import sys
from functools import lru_cache

import numpy as np
import pyarrow as pa
import rerun as rr

# One instance of each component the recorder sends, to read its descriptor and Arrow type.
_TEMPLATES = (
    lambda: rr.Points3D.columns(positions=np.zeros((1, 3), np.float32), radii=np.zeros(1, np.float32),
                                colors=np.zeros(1, np.uint32), labels=["a"]),
    lambda: rr.Ellipsoids3D.columns(centers=np.zeros((1, 3), np.float32), half_sizes=np.ones((1, 3), np.float32),
                                    colors=np.zeros(1, np.uint32), fill_mode=["MajorWireframe"],
                                    line_radii=np.zeros(1, np.float32)),
    lambda: rr.LineStrips3D.columns(strips=np.zeros((1, 2, 3), np.float32), colors=np.zeros(1, np.uint32),
                                    radii=np.zeros(1, np.float32)),
    lambda: rr.Clear.columns(is_recursive=np.zeros(1, dtype=bool)),
    lambda: rr.Scalars.columns(scalars=np.zeros(1)),
    lambda: rr.TextLog.columns(text=["a"], level=["INFO"]),
    # The links' margins [dB] (world/margins): a value of the recorder's own, one per link.
    lambda: rr.AnyValues.columns(margin_db=np.zeros(1)),
    lambda: rr.LineStrips3D.columns(strips=np.zeros((1, 2, 3), np.float32), labels=["a"]),
)

#: ``Ellipsoids3D:fill_mode`` as Rerun stores it (the enum's value).
MAJOR_WIREFRAME = 1


def skip_pandas_probe() -> bool:
    """Keep pyarrow from importing pandas to ask whether an input is a pandas object.

    pyarrow's first ``pa.array`` (Rerun calls it for every archetype) imports pandas, when it
    is installed, only to tell Series and DataFrames apart: about 40 MB and 0.25 s of CPU in
    a process that never uses pandas. This answers that probe with "no pandas" once, while
    pandas is not imported yet; explicit pandas calls (``to_pandas``, ``from_pandas``)
    import it as usual later, since pyarrow retries the import whenever one needs it. Until
    then, ``pa.array(a_series)`` converts the Series as a sequence. Returns whether the
    probe was answered here (False if pandas or the probe came first)."""
    if "pandas" in sys.modules:
        return False
    finder = _NoPandas()
    sys.meta_path.insert(0, finder)
    try:
        pa.lib._pandas_api.have_pandas  # noqa: B018 - the probe, answered without pandas
    finally:
        sys.meta_path.remove(finder)
    return finder.refused


class _NoPandas:
    """An import hook that refuses pandas (and only while the probe runs)."""

    def __init__(self) -> None:
        self.refused = False

    def find_spec(self, name: str, path=None, target=None):
        if name == "pandas" or name.startswith("pandas."):
            self.refused = True
            raise ModuleNotFoundError(f"{name} skipped by uwcover's recorder", name=name)
        return None


class Column:
    """One component column, as ``send_columns`` takes it (the two methods it calls)."""

    __slots__ = ("descriptor", "array")

    def __init__(self, descriptor, array: pa.Array) -> None:
        self.descriptor, self.array = descriptor, array

    def component_descriptor(self):
        return self.descriptor

    def as_arrow_array(self) -> pa.Array:
        return self.array


@lru_cache(maxsize=None)
def _spec(component: str):
    """``(descriptor, Arrow list type)`` of ``component``."""
    for make in _TEMPLATES:
        for c in make():
            if c.component_descriptor().component == component:
                return c.component_descriptor(), c.as_arrow_array().type
    raise KeyError(component)


@lru_cache(maxsize=None)
def _layout(component: str):
    """How ``component``'s values are laid out: ``(descriptor, list type, shape, item type,
    numpy dtype)``; shape ``"vec3"`` (fixed-size lists of 3), ``"strips"`` (lists of vec3,
    a segment each here), ``"text"`` or ``"flat"`` (one primitive a value)."""
    descriptor, kind = _spec(component)
    item = kind.value_type
    if pa.types.is_fixed_size_list(item):
        return descriptor, kind, "vec3", item, np.float32
    if pa.types.is_list(item):
        return descriptor, kind, "strips", item, np.float32
    if pa.types.is_string(item):
        return descriptor, kind, "text", item, None
    return descriptor, kind, "flat", item, item.to_pandas_dtype()


def _offsets(lengths, total: int) -> np.ndarray:
    if lengths is None:
        return np.arange(total + 1, dtype=np.int32)
    out = np.zeros(len(lengths) + 1, dtype=np.int32)
    np.cumsum(lengths, out=out[1:])
    return out


def _floats(flat: np.ndarray) -> pa.Array:
    # Zero-copy over the (contiguous float32) numpy buffer, without pa.array's inference.
    return pa.Array.from_buffers(pa.float32(), len(flat), [None, pa.py_buffer(flat)])


def column(component: str, values, lengths=None) -> Column:
    """The column of ``component`` holding ``values``, ``lengths[i]`` of them in row i (one a
    row when None)."""
    descriptor, kind, shape, item, dtype = _layout(component)
    if shape == "vec3":                          # [m]
        flat = np.ascontiguousarray(values, dtype=np.float32).reshape(-1)
        n = len(flat) // 3
        inner = pa.Array.from_buffers(item, n, [None], children=[_floats(flat)])
    elif shape == "strips":                      # (m, 2, 3), each a segment
        flat = np.ascontiguousarray(values, dtype=np.float32).reshape(-1)
        n = len(flat) // 6
        points = pa.Array.from_buffers(item.value_type, 2 * n, [None], children=[_floats(flat)])
        inner = pa.Array.from_buffers(item, n, [None, pa.py_buffer(np.arange(0, 2 * n + 1, 2, dtype=np.int32))],
                                      children=[points])
    elif shape == "text":
        inner = pa.array(list(values), item)
        n = len(inner)
    else:
        inner = pa.array(np.asarray(values, dtype=dtype).reshape(-1), item)
        n = len(inner)
    offsets = _offsets(lengths, n)
    if offsets[-1] != n:
        raise ValueError(f"{component}: {n} values, lengths summing to {offsets[-1]}")
    return Column(descriptor, pa.Array.from_buffers(kind, len(offsets) - 1, [None, pa.py_buffer(offsets)],
                                                    children=[inner]))


class TimeColumn:
    """One index column, as ``send_columns`` takes it (``rr.TimeColumn`` converts durations
    through numpy's timedelta64 at about half a millisecond a call)."""

    __slots__ = ("name", "array")

    def __init__(self, name: str, array: pa.Array) -> None:
        self.name, self.array = name, array

    def timeline_name(self) -> str:
        return self.name

    def as_arrow_array(self) -> pa.Array:
        return self.array


def times(seconds, drops) -> list:
    """The index columns of rows at ``seconds`` [s] (simulated time) and ``drops`` (robots
    dropped so far). Whole nanoseconds, rounded: Rerun would truncate float seconds
    (0.3 s -> 299999999 ns)."""
    ns = np.rint(np.asarray(seconds, dtype=float) * 1e9).astype(np.int64)
    seq = np.asarray(drops, dtype=np.int64)
    return [TimeColumn("sim_time", pa.Array.from_buffers(_DURATION_NS, len(ns), [None, pa.py_buffer(ns)])),
            TimeColumn("deployment", pa.Array.from_buffers(_INT64, len(seq), [None, pa.py_buffer(seq)]))]


_DURATION_NS, _INT64 = pa.duration("ns"), pa.int64()
