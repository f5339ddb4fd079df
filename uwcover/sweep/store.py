"""Rows to Parquet as they come, safe against a crash and resumable.

While a sweep runs, each batch of rows is one part file in ``OUT.parts/`` (written to a
hidden temporary name, then renamed: a part is whole or absent). When the sweep ends the
parts and any earlier ``OUT`` are joined into ``OUT`` (temporary file and rename) and the
parts are removed. A crash or Ctrl-C loses only the tasks in flight; ``resume`` reads the
``key`` column of ``OUT`` and the parts to skip what is done. ``OUT.parts/`` alone is a
Parquet dataset too: ``pyarrow.parquet.read_table("OUT.parts")`` reads an unfinished sweep.

The schema says what the file holds: each field's unit as its metadata (``b"unit"``, from
:data:`~.task.UNITS`), and the file's metadata the uwcover version that wrote it
(``b"uwcover_version"``) and, for a sweep, the sweep file's text (``b"sweep_toml"``).
``failed_checks`` is a list of check names and ``loc_by_hops`` a list of records (one a hop
count); files written before they were lists (a comma-joined string, a JSON object) are read
as if they were (:func:`conform`), by ``report`` and by ``--resume`` alike.
"""
from __future__ import annotations

import os
import shutil
from pathlib import Path

import json

from uwcover.errors import InputError
from uwcover.sweep.task import COLUMNS, LIST_ITEMS, UNITS


def _arrow():
    try:
        import pyarrow
        import pyarrow.parquet
    except ImportError:
        raise InputError("pyarrow", "", "Parquet output needs the study extra: "
                         "pip install 'uwcover[study]'") from None
    return pyarrow, pyarrow.parquet


def _field(pa, name: str, kind):
    kinds = {str: pa.string(), int: pa.int64(), float: pa.float64(), bool: pa.bool_()}
    if kind is list:
        item = LIST_ITEMS[name]
        kind_ = pa.list_(pa.struct([_field(pa, k, v) for k, v in item.items()])
                         if isinstance(item, dict) else kinds[item])
    else:
        kind_ = kinds[kind]
    unit = UNITS.get(name)
    return pa.field(name, kind_, metadata=None if unit is None else {b"unit": unit.encode()})


def schema(metadata: dict[str, str] | None = None):
    """The results' Parquet schema: :data:`~.task.COLUMNS` with their units, and ``metadata``
    (the version that wrote it is always there)."""
    from uwcover._version import __version__

    pa, _ = _arrow()
    meta = {b"uwcover_version": __version__.encode()}
    meta.update({k.encode(): v.encode() for k, v in (metadata or {}).items()})
    return pa.schema([_field(pa, name, kind) for name, kind in COLUMNS.items()], metadata=meta)


class ResultStore:
    """The Parquet file ``out`` of a sweep. Without ``resume``, an existing ``out`` (or
    unfinished parts of one) is refused: results are never overwritten silently."""

    def __init__(self, out: str | Path, *, resume: bool = False, metadata: dict[str, str] | None = None):
        self.pa, self.pq = _arrow()
        self.out = Path(out)
        self.parts = self.out.with_name(self.out.name + ".parts")
        if not resume:
            for p in (self.out, self.parts):
                if p.exists():
                    raise InputError(p, "", "exists; pass --resume to continue that sweep, "
                                     "or choose another --out")
        if self.out.exists() and not self.out.is_file():
            raise InputError(self.out, "", "is not a file")
        self.schema = schema(metadata)  # ``metadata``: the file's, e.g. {"sweep_toml": text}
        self._next = 1 + max((int(p.stem.split("-")[1]) for p in self._part_files()), default=0)

    def _part_files(self) -> list[Path]:
        if not self.parts.is_dir():
            return []
        return sorted(p for p in self.parts.glob("part-*.parquet"))

    def _sources(self) -> list[Path]:
        return ([self.out] if self.out.is_file() else []) + self._part_files()

    def done_keys(self) -> set[str]:
        """Keys of the rows already written (the finished file and the parts)."""
        keys: set[str] = set()
        for p in self._sources():
            try:
                keys.update(self.pq.read_table(p, columns=["key"]).column("key").to_pylist())
            except Exception as err:
                raise InputError(p, "", f"cannot read it as sweep results: {err}") from None
        return keys

    def write(self, rows: list[dict]) -> None:
        """One part file for ``rows``, whole or absent. A write error (a full disk) is an
        :class:`~uwcover.files.OutputError` naming the parts folder (exit status 2); the parts
        written before stay, for ``--resume``."""
        if not rows:
            return
        table = self.pa.Table.from_pylist(rows, schema=self.schema)
        name = f"part-{self._next:06d}.parquet"
        self._next += 1
        tmp = self.parts / f".{name}.tmp"
        try:
            self.parts.mkdir(parents=True, exist_ok=True)
            self.pq.write_table(table, tmp)
            with open(tmp, "rb") as fh:
                os.fsync(fh.fileno())
            os.replace(tmp, self.parts / name)
        except OSError as err:
            _unlink(tmp)
            raise _cannot_write(self.parts, err, "; the rows written so far stay: --resume "
                                "continues once there is room") from None

    def finish(self) -> int:
        """Join everything into ``out`` (one row per key, the first written); remove the
        parts. Returns the rows in ``out``."""
        sources = self._sources()
        # Each source as this schema has it: parts or a file of an earlier version too.
        tables = [conform(self.pq.read_table(p), self.schema) for p in sources]
        table = self.pa.concat_tables(tables) if tables else self.schema.empty_table()
        keys = table.column("key").to_pylist()
        first = {}
        for i, k in enumerate(keys):
            first.setdefault(k, i)
        if len(first) != len(keys):
            table = table.take(sorted(first.values()))
        tmp = self.out.with_name(f".{self.out.name}.tmp")
        try:
            self.out.parent.mkdir(parents=True, exist_ok=True)
            self.pq.write_table(table, tmp)
            with open(tmp, "rb") as fh:
                os.fsync(fh.fileno())
            os.replace(tmp, self.out)
        except OSError as err:
            _unlink(tmp)
            raise _cannot_write(self.out, err, f"; every row is kept in {self.parts.name}: "
                                "--resume joins them once there is room") from None
        if self.parts.is_dir():
            shutil.rmtree(self.parts)
        return table.num_rows


def _unlink(path: Path) -> None:
    try:
        path.unlink(missing_ok=True)
    except OSError:
        pass


def _cannot_write(path: Path, err: OSError, then: str):
    from uwcover.files import OutputError

    problem = err.strerror or (str(err).splitlines()[0][:200] if str(err) else type(err).__name__)
    return OutputError(path, "", f"cannot write: {problem}{then}")


def conform(table, target=None):
    """A results table (of this version or an earlier one) in the schema ``target`` (default
    :func:`schema` with the table's own metadata): columns it lacks become null, columns the
    schema does not know are dropped, and a list column an earlier version wrote as text is
    read into its list (:func:`_as_list`)."""
    import pyarrow as pa

    if target is None:
        target = schema().with_metadata(table.schema.metadata or {})
    cols = []
    for f in target:
        if f.name not in table.column_names:
            cols.append(pa.nulls(table.num_rows, f.type))
            continue
        col = table.column(f.name)
        if pa.types.is_list(f.type) and (pa.types.is_string(col.type) or pa.types.is_large_string(col.type)):
            col = pa.array([_as_list(f.name, v) for v in col.to_pylist()], type=f.type)
        cols.append(col.cast(f.type))
    return pa.Table.from_arrays(cols, schema=target)


def _as_list(name: str, text: str | None):
    """A list column's value from the text an earlier version wrote: ``failed_checks`` was
    the names joined by commas (``""``: none failed), ``loc_by_hops`` a JSON object by hop
    count."""
    if text is None:
        return None
    if name == "loc_by_hops":
        from uwcover.sweep.task import hops_items

        return hops_items(json.loads(text))
    return [c for c in text.split(",") if c]


def read_table(path: str | Path):
    """A results file (or an unfinished ``OUT.parts`` folder) in this version's schema,
    with the file's own metadata (:func:`conform`); raises what pyarrow raises."""
    _, pq = _arrow()
    return conform(pq.read_table(path))


def read_rows(path: str | Path) -> list[dict]:
    """The rows of a results file (or of an unfinished ``OUT.parts`` folder)."""
    return read_table(path).to_pylist()


def read_results(path: str | Path) -> tuple[list[dict], dict[str, str]]:
    """The rows of the results file ``path`` (this version's layout, :func:`conform`) and
    its metadata as text (``uwcover_version``, ``sweep_toml``, ...; none in a file of an
    earlier version). A file that is not sweep results: :class:`InputError`."""
    _, pq = _arrow()
    path = Path(path)
    if not path.exists():
        raise InputError(path, "", "no such results file")
    try:
        table = pq.read_table(path)
    except Exception as err:
        raise InputError(path, "", f"cannot read it as Parquet: {err}") from None
    if "key" not in table.column_names:
        raise InputError(path, "", "not a results file of uwcover sweep (no key column)")
    try:
        rows = conform(table).to_pylist()
    except Exception as err:  # a column of another type than any version wrote
        raise InputError(path, "", f"cannot read it as sweep results: {err}") from None
    meta = {k.decode(): v.decode("utf-8", "replace") for k, v in (table.schema.metadata or {}).items()
            if not k.startswith((b"ARROW:", b"pandas"))}
    return rows, meta
