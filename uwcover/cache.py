"""Results worth keeping between runs, on disk: the ``blueprint`` policy's plan and the planned
placement of ``uwcover estimate`` / ``uwcover site`` (tens of seconds to minutes each, the
same for every seed of a study).

An entry is keyed by everything the result depends on: the inputs (floats by their exact
bits, scenes field by field with the bytes of every file they name), uwcover's version and
the bytes of uwcover's own source files, so an edited planner never serves an old plan.
The folder is ``UWCOVER_CACHE`` when set (``off``: no cache), else the user's cache folder
(``platformdirs.user_cache_dir("uwcover")``). Entries are written whole or not at all (a
temporary file renamed), read back through their own decoder (JSON or ``.npz`` arrays, never
pickle), and made once when several processes ask at the same time (a lock per entry, where
the platform has ``fcntl``). An entry that cannot be read is made again; a folder that
cannot be written leaves the result uncached, and the run goes on.
"""
from __future__ import annotations

import dataclasses
import hashlib
import logging
import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

import numpy as np

from uwcover._version import __version__

T = TypeVar("T")
log = logging.getLogger(__name__)
#: Bumped when the entries' layout changes.
LAYOUT = 1
_SOURCE: list[str] = []


def folder() -> Path | None:
    """Where the entries live, or None when caching is off (``UWCOVER_CACHE=off``)."""
    env = os.environ.get("UWCOVER_CACHE")
    if env is not None and env.strip().lower() in ("off", "0", "no", "false", ""):
        return None
    if env:
        return Path(env).expanduser()
    import platformdirs

    return Path(platformdirs.user_cache_dir("uwcover"))


def source_digest() -> str:
    """sha256 of uwcover's own ``.py`` files (paths and bytes), once per process."""
    if not _SOURCE:
        root = Path(__file__).resolve().parent
        h = hashlib.sha256()
        for path in sorted(root.rglob("*.py")):
            h.update(str(path.relative_to(root)).encode())
            h.update(b"\0")
            h.update(path.read_bytes())
        _SOURCE.append(h.hexdigest())
    return _SOURCE[0]


def fingerprint(value: Any) -> str:
    """sha256 of ``value``: numbers (floats by their bits), strings, None, sequences, dicts,
    arrays, dataclasses (field by field) and paths (the path and the file's bytes). Anything
    else raises ``TypeError``: a key must say exactly what the result depends on."""
    h = hashlib.sha256()
    _feed(h, value)
    return h.hexdigest()


def _feed(h, value: Any) -> None:
    if value is None or isinstance(value, (bool, str)):
        h.update(f"{type(value).__name__}:{value!s}\0".encode())
    elif isinstance(value, (int, np.integer)):
        h.update(f"int:{int(value)}\0".encode())
    elif isinstance(value, (float, np.floating)):
        h.update(f"float:{float(value).hex()}\0".encode())
    elif isinstance(value, Path):
        h.update(f"path:{value}\0".encode())
        h.update(hashlib.sha256(value.read_bytes()).digest() if value.is_file() else b"missing")
    elif isinstance(value, np.ndarray):
        h.update(f"array:{value.dtype.str}:{value.shape}\0".encode())
        h.update(np.ascontiguousarray(value).tobytes())
    elif dataclasses.is_dataclass(value) and not isinstance(value, type):
        h.update(f"dataclass:{type(value).__qualname__}\0".encode())
        for f in dataclasses.fields(value):
            h.update(f"{f.name}=".encode())
            _feed(h, getattr(value, f.name))
    elif isinstance(value, dict):
        h.update(f"dict:{len(value)}\0".encode())
        for k in sorted(value, key=str):
            _feed(h, str(k))
            _feed(h, value[k])
    elif isinstance(value, (list, tuple)):
        h.update(f"seq:{len(value)}\0".encode())
        for v in value:
            _feed(h, v)
    else:
        raise TypeError(f"cannot key a cache entry on a {type(value).__name__}")


def remember(kind: str, key: Any, make: Callable[[], T], dump: Callable[[T, Path], None],
             load: Callable[[Path], T], suffix: str, *, say: Callable[[str], None] | None = None) -> T:
    """``make()``, or the entry made by an earlier call with the same ``kind`` and ``key``.

    ``dump(result, path)`` writes an entry, ``load(path)`` reads one back (raising on a bad
    one); ``suffix``: the entry's file name ending. ``say``: told when an entry is used."""
    root = folder()
    if root is None:
        return make()
    try:
        name = fingerprint((LAYOUT, kind, __version__, source_digest(), key))
    except TypeError as err:   # a key this module cannot read exactly: not cached
        log.info("%s not cached: %s", kind, err)
        return make()
    path = root / kind / f"{name}{suffix}"
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        log.warning("cache folder %s cannot be made (%s): not cached", path.parent, err)
        return make()
    with _locked(path):
        if path.is_file():
            try:
                out = load(path)
                log.info("%s: from the cache, %s", kind, path)
                if say:
                    say(f"from the cache ({path.name})")
                return out
            except Exception as err:  # a torn or foreign file: made again, then replaced
                log.warning("cache entry %s unreadable (%s): made again", path, err)
        out = make()
        try:
            fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=".tmp-", suffix=suffix)
            os.close(fd)
            try:
                dump(out, Path(tmp))
                os.replace(tmp, path)
            finally:
                if os.path.exists(tmp):
                    os.unlink(tmp)
        except OSError as err:
            log.warning("cache entry %s not written (%s)", path, err)
        return out


class _locked:
    """An exclusive lock on ``path``'s lock file while an entry is looked up and made: a
    second process asking for the same entry waits, then reads it."""

    def __init__(self, path: Path):
        self.path = path.with_name(path.name + ".lock")
        self.handle = None

    def __enter__(self) -> None:
        try:
            import fcntl

            self.handle = open(self.path, "w")
            fcntl.flock(self.handle, fcntl.LOCK_EX)
        except (ImportError, OSError):
            if self.handle is not None:
                self.handle.close()
            self.handle = None

    def __exit__(self, *exc) -> None:
        if self.handle is not None:
            self.handle.close()   # closing drops the lock
