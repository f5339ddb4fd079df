"""Reading a Rerun .rrd file back for the tests: chunks per entity, rows of one component."""
from __future__ import annotations

from collections import defaultdict
from pathlib import Path

import pyarrow as pa
import rerun as rr


def chunks_by_entity(path: Path) -> dict[str, list]:
    """Every chunk of the recording at ``path``, keyed by entity path (no leading slash)."""
    out = defaultdict(list)
    for chunk in rr.chunk.RrdReader(path).stream():
        out[chunk.entity_path.lstrip("/")].append(chunk)
    return out


def seconds(column) -> list:
    """A timeline column as plain values: durations in seconds, sequences as they are."""
    if pa.types.is_duration(column.type):
        return (column.cast(pa.int64()).to_numpy() / 1e9).tolist()
    return column.to_pylist()


def rows(chunks, component: str, timeline: str = "sim_time") -> list[tuple]:
    """``[(time, value)]`` of ``component`` in ``chunks``, in time order (stable: rows of one
    instant keep their logging order); static rows have time None."""
    out = []
    for c in chunks:
        b = c.to_record_batch()
        if component not in b.schema.names:
            continue
        values = b.column(component).to_pylist()
        times = seconds(b.column(timeline)) if timeline in b.schema.names else [None] * len(values)
        out += list(zip(times, values))
    return sorted(out, key=lambda tv: -1 if tv[0] is None else tv[0])


def per_instant(chunks, component: str) -> dict[tuple[float, int], object]:
    """The last row of each instant, keyed by (sim_time, deployment)."""
    out = {}
    for (t, v), (d, _) in zip(rows(chunks, component), rows(chunks, component, timeline="deployment")):
        out[(t, d)] = v
    return out


def last_per_instant(chunks, component: str) -> dict[float, object]:
    """What the viewer shows at each instant that has rows: the last row of that instant."""
    return {t: v for t, v in rows(chunks, component)}


def step_rows(chunks, component: str = "Points3D:positions") -> int:
    """How many rows of ``chunks`` hold ``component`` (a Clear row holds none)."""
    return sum(c.num_rows for c in chunks if component in c.to_record_batch().schema.names)


def column(chunks, component: str) -> list:
    """Every element of every row of ``component`` in ``chunks``, flattened, in chunk order."""
    values = []
    for c in chunks:
        b = c.to_record_batch()
        if component in b.schema.names:
            for row in b.column(component).to_pylist():
                values += row
    return values


def unpack(packed: int) -> tuple[int, int, int]:
    """A Rerun colour (packed 0xRRGGBBAA) as its (r, g, b)."""
    return (packed >> 24) & 255, (packed >> 16) & 255, (packed >> 8) & 255


def blueprint_rows(path) -> dict[str, dict[str, list]]:
    """The blueprint store of the .rrd at ``path``: entity -> component -> values."""
    reader = rr.chunk.RrdReader(path)
    (bp,) = reader.blueprints()
    out: dict[str, dict[str, list]] = defaultdict(lambda: defaultdict(list))
    for chunk in reader.stream(store=bp):
        b = chunk.to_record_batch()
        for name in b.schema.names:
            if ":" not in name:  # row ids and time columns
                continue
            out[chunk.entity_path][name] += b.column(name).to_pylist()
    return out


ROW_ID = "rerun.controls.RowId"


def timeline(chunks, component: str, timeline_name: str = "sim_time", ancestors=()) -> list[tuple]:
    """``[(time, row id, value)]`` of every row of ``chunks`` holding ``component``, or a
    Clear (value None), sorted as the viewer resolves them: by time, then by row id (Rerun's
    row ids grow in the order rows are sent, and a latest-at query takes the greatest).
    ``ancestors``: chunks of an ancestor entity, whose recursive Clears clear this one too."""
    out = []
    for c, own in [(c, True) for c in chunks] + [(c, False) for c in ancestors]:
        b = c.to_record_batch()
        names = b.schema.names
        if timeline_name not in names:
            continue
        times = seconds(b.column(timeline_name))
        ids = b.column(ROW_ID).to_pylist()
        values = b.column(component).to_pylist() if own and component in names else [None] * len(times)
        clears = b.column("Clear:is_recursive").to_pylist() if "Clear:is_recursive" in names else [None] * len(times)
        for t, row, v, cl in zip(times, ids, values, clears):
            if cl is not None and (own or cl == [True]):
                out.append((t, row, None))
            elif v is not None:
                out.append((t, row, v))
    return sorted(out, key=lambda r: (r[0], r[1]))


def latest_at(resolved: list[tuple], t: float):
    """What the viewer shows of one entity's component at time ``t``: the value of the last
    row at or before ``t`` (None if there is none, or it is a Clear). ``resolved`` is
    :func:`timeline`'s list."""
    from bisect import bisect_right

    k = bisect_right([r[0] for r in resolved], t + 1e-9)
    return resolved[k - 1][2] if k else None
