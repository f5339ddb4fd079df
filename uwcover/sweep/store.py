"""Rows to Parquet as they come, safe against a crash and resumable.

While a sweep runs, each batch of rows is one part file in ``OUT.parts/`` (written to a
hidden temporary name, then renamed: a part is whole or absent). When the sweep ends the
parts and any earlier ``OUT`` are joined into ``OUT`` (temporary file and rename) and the
parts are removed. A crash or Ctrl-C loses only the tasks in flight; ``resume`` reads the
``key`` column of ``OUT`` and the parts to skip what is done. ``OUT.parts/`` alone is a
Parquet dataset too: ``pyarrow.parquet.read_table("OUT.parts")`` reads an unfinished sweep.
"""
from __future__ import annotations

import os
import shutil
from pathlib import Path

from uwcover.errors import InputError
from uwcover.sweep.task import COLUMNS


def _arrow():
    try:
        import pyarrow
        import pyarrow.parquet
    except ImportError:
        raise InputError("pyarrow", "", "Parquet output needs the study extra: "
                         "pip install 'uwcover[study]'") from None
    return pyarrow, pyarrow.parquet


def schema():
    pa, _ = _arrow()
    kinds = {str: pa.string(), int: pa.int64(), float: pa.float64(), bool: pa.bool_()}
    return pa.schema([(name, kinds[kind]) for name, kind in COLUMNS.items()])


class ResultStore:
    """The Parquet file ``out`` of a sweep. Without ``resume``, an existing ``out`` (or
    unfinished parts of one) is refused: results are never overwritten silently."""

    def __init__(self, out: str | Path, *, resume: bool = False):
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
        self.schema = schema()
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
        tables = [self.pq.read_table(p).cast(self.schema) if p != self.out else
                  _conform(self.pq.read_table(p), self.schema) for p in sources]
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


def _conform(table, schema):
    """An earlier results file in this schema (columns it lacks become null)."""
    import pyarrow as pa

    cols = [table.column(f.name).cast(f.type) if f.name in table.column_names
            else pa.nulls(table.num_rows, f.type) for f in schema]
    return pa.Table.from_arrays(cols, schema=schema)


def read_rows(path: str | Path) -> list[dict]:
    """The rows of a results file (or of an unfinished ``OUT.parts`` folder)."""
    _, pq = _arrow()
    return pq.read_table(path).to_pylist()
