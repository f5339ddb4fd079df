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


def _offsets(lengths, rows: int | None, total: int) -> np.ndarray:
    if lengths is None:
        return np.arange(total + 1, dtype=np.int32)
    out = np.zeros(len(lengths) + 1, dtype=np.int32)
    np.cumsum(lengths, out=out[1:])
    return out


def column(component: str, values, lengths=None) -> Column:
    """The column of ``component`` holding ``values``, ``lengths[i]`` of them in row i (one a
    row when None)."""
    descriptor, kind = _spec(component)
    item = kind.value_type
    if pa.types.is_fixed_size_list(item):        # vec3 [m]
        flat = np.ascontiguousarray(values, dtype=np.float32).reshape(-1)
        inner = pa.FixedSizeListArray.from_arrays(pa.array(flat, item.value_type), type=item)
        n = len(flat) // 3
    elif pa.types.is_list(item):                 # strips: (m, 2, 3), each a segment
        flat = np.ascontiguousarray(values, dtype=np.float32).reshape(-1)
        points = item.value_type
        m = len(flat) // 6
        inner = pa.ListArray.from_arrays(np.arange(0, 2 * m + 1, 2, dtype=np.int32),
                                         pa.FixedSizeListArray.from_arrays(pa.array(flat, points.value_type),
                                                                           type=points), type=item)
        n = m
    else:
        if pa.types.is_string(item):
            inner = pa.array(list(values), item)
        else:
            inner = pa.array(np.asarray(values, dtype=item.to_pandas_dtype()).reshape(-1), item)
        n = len(inner)
    return Column(descriptor, pa.ListArray.from_arrays(pa.array(_offsets(lengths, None, n), pa.int32()),
                                                       inner, type=kind))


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
    ns = pa.array(np.round(np.asarray(seconds, dtype=float) * 1e9).astype(np.int64), pa.int64())
    return [TimeColumn("sim_time", ns.view(pa.duration("ns"))),
            TimeColumn("deployment", pa.array(np.asarray(drops, dtype=np.int64), pa.int64()))]
