"""uwcover/sinks/columns.py: the columns built from numpy are the ones Rerun's archetypes make."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pyarrow as pa
import pytest
import rerun as rr

from uwcover.sinks.columns import MAJOR_WIREFRAME, column, times

RNG = np.random.default_rng(0)
P = RNG.random((5, 3))
S = RNG.random((5, 2, 3))
LENGTHS = [2, 0, 3]


def _theirs(columns, component: str) -> pa.Array:
    (c,) = [c for c in columns if c.component_descriptor().component == component]
    return c.as_arrow_array()


@pytest.mark.parametrize("component, values, archetype", [
    ("Points3D:positions", P, lambda v: rr.Points3D.columns(positions=v.astype(np.float32))),
    ("Points3D:colors", np.arange(5), lambda v: rr.Points3D.columns(colors=v.astype(np.uint32))),
    ("Points3D:radii", np.linspace(0.1, 1, 5), lambda v: rr.Points3D.columns(radii=v.astype(np.float32))),
    ("Points3D:labels", list("abcde"), lambda v: rr.Points3D.columns(labels=v)),
    ("Ellipsoids3D:half_sizes", P, lambda v: rr.Ellipsoids3D.columns(half_sizes=v.astype(np.float32))),
    ("LineStrips3D:strips", S, lambda v: rr.LineStrips3D.columns(strips=v.astype(np.float32))),
    ("LineStrips3D:labels", list("abcde"), lambda v: rr.LineStrips3D.columns(labels=v)),
    ("margin_db", np.linspace(-3, 30, 5), lambda v: rr.AnyValues.columns(margin_db=v)),
])
def test_partitioned_columns_equal_the_archetypes(component, values, archetype):
    mine = column(component, values, LENGTHS).as_arrow_array()
    mine.validate(full=True)  # built from buffers, unchecked: every offset and length must hold
    theirs = _theirs(archetype(values).partition(LENGTHS), component)
    assert mine.type == theirs.type
    assert mine.equals(theirs), (mine, theirs)
    assert [len(row) for row in mine.to_pylist()] == LENGTHS


def test_one_value_a_row_by_default():
    for component, values, theirs in [
            ("Scalars:scalars", [1.5, -2.0], rr.Scalars.columns(scalars=[1.5, -2.0])),
            ("TextLog:level", ["INFO", "WARN"], rr.TextLog.columns(text=["a", "b"], level=["INFO", "WARN"])),
            ("Clear:is_recursive", [False, True], rr.Clear.columns(is_recursive=[False, True])),
            ("Ellipsoids3D:fill_mode", [MAJOR_WIREFRAME] * 2,
             rr.Ellipsoids3D.columns(fill_mode=["MajorWireframe"] * 2))]:
        assert column(component, values).as_arrow_array().equals(_theirs(theirs, component)), component


def test_lengths_must_add_up_to_the_values():
    with pytest.raises(ValueError, match="5 values, lengths summing to 4"):
        column("Points3D:positions", P, [2, 2])


def test_times_are_rounded_nanoseconds_and_sequences():
    sim, drops = times([0.1 * 3, 2.0], [1, 7])
    theirs = rr.TimeColumn("sim_time", duration=np.array([300_000_000, 2_000_000_000], dtype="timedelta64[ns]"))
    assert sim.timeline_name() == "sim_time" and sim.as_arrow_array().equals(theirs.as_arrow_array())
    assert drops.timeline_name() == "deployment" and drops.as_arrow_array().to_pylist() == [1, 7]


def test_a_recording_does_not_import_pandas(tmp_path):
    """In a fresh process, a recorder opened, fed and closed leaves pandas unimported (when it
    is installed at all), and pandas still works when asked for by name afterwards."""
    import subprocess
    import sys

    code = f"""
import sys
import numpy as np
from uwcover import events as ev
from uwcover.scene import parse_scene
from uwcover.sinks.recording import Recorder
scene = parse_scene({{"name": "p", "seed": 0, "workspace": {{"min": [0, 0, 0], "max": [40, 40, 40]}},
                     "ships": [{{"name": "p1", "position": [5, 5, 0], "robots": 1}}]}})
with Recorder(scene, rrd={str(tmp_path / "run.rrd")!r}) as rec:
    p = np.array([5.0, 5.0, 0.0])
    rec(ev.Dropped(0.0, 0, 0, 1, 10.0, 2.0, p))
    rec(ev.Arrived(0.0, 0, p, p, 0, 0, 1, 0.1))
print("pandas" in sys.modules)
try:
    import pandas  # noqa: F401
except ImportError:
    print("absent")
else:
    import pyarrow as pa
    print(type(pa.table({{"a": [1, 2]}}).to_pandas()).__name__)
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         cwd=Path(__file__).resolve().parent.parent).stdout.split()
    assert out[0] == "False"
    assert out[1] in ("DataFrame", "absent")
    assert (tmp_path / "run.rrd").stat().st_size > 0
