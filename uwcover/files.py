"""Writing output files: the one place that decides how a result reaches the disk.

Rules every command follows:

- A reader never sees half a file: a regular target is written to a temporary file in the
  same folder, flushed to the disk (``fsync``) and renamed over the target.
- A target that is not a regular file (a device such as ``/dev/null`` or ``/dev/full``, a
  FIFO, ``/dev/stdout``) is written directly, never renamed over: renaming would replace the
  node itself. ``-`` means standard output.
- An output path that is one of the command's inputs is refused (:func:`refuse_inputs`).
- Every write error is an :class:`OutputError` (exit status 2) naming the path; a command
  says "wrote" only after the bytes are written and flushed.
- A run's files are published together, in one atomic step (:class:`Publication`): written
  into a staging folder inside the output folder, which becomes a version folder, and one
  rename of the symlink ``.current`` (that every output name goes through) publishes them
  all, so an interrupted, failed or killed run leaves the previous complete one untouched
  and no reader ever sees two runs mixed. A lock file refuses a second run into the same
  folder while one is writing.

Also :func:`save_traceback`, where every command's guard puts the traceback of an internal
error (exit status 3).
"""
from __future__ import annotations

import errno
import hashlib
import os
import shutil
import stat
import sys
import tempfile
import traceback
from pathlib import Path
from typing import Callable, Iterable

#: ``fsync`` on these (pipes, terminals, some devices) says "not supported": nothing to flush.
_NO_FSYNC = {errno.EINVAL, errno.ENOTSUP, errno.EROFS, errno.EBADF}
STDOUT = "-"
#: The folder of a run's staged files, inside its output folder; renamed to a version folder
#: (VERSION_PREFIX) once every file is written and flushed, and published when CURRENT, the
#: symlink every output name goes through, is replaced to name it (:class:`Publication`).
STAGING_PREFIX = ".staging-"
VERSION_PREFIX = ".run-"
CURRENT = ".current"
#: uwcover 0.2's commit marker (a staging folder renamed before its files were moved in one by
#: one): still rolled forward when a folder of that version holds one.
READY = ".ready"
LOCK = ".lock"
#: The files ``uwcover run`` publishes into its output folder, in the order it names them.
RUN_OUTPUTS = ("deployment.json", "verdict.json", "recording.rrd", "figure.png")


class OutputError(ValueError):
    """An output cannot be written: exit status 2, one line naming the path (the same shape
    as :class:`uwcover.errors.InputError`, which this layer cannot import; every command's
    guard treats both alike)."""

    def __init__(self, path: str | Path, key: str, problem: str):
        self.path = str(path)
        self.key = key
        self.problem = problem
        super().__init__((f"{self.path}: {key}: " if key else f"{self.path}: ") + problem)


def _problem(err: OSError) -> str:
    return err.strerror or str(err)


def is_special(path: str | Path) -> bool:
    """``path`` is ``-`` or names something that is not a regular file (or a symlink to one):
    a device, a FIFO, a socket, ``/dev/stdout``. Those are written directly."""
    if str(path) == STDOUT:
        return True
    try:
        st = os.stat(path)
    except (OSError, ValueError):
        return False
    if stat.S_ISDIR(st.st_mode):
        return False
    if not stat.S_ISREG(st.st_mode):
        return True
    real = os.path.realpath(path)
    return real.startswith(("/proc/", "/dev/"))  # /dev/stdout -> /proc/self/fd/1 -> a file


def check_target(path: str | Path, flag: str = "") -> None:
    """Refuse an output path that cannot be a file: a directory, or a path under a file.
    Raises :class:`OutputError` naming it (and ``flag``)."""
    if str(path) == STDOUT:
        return
    p = Path(path)
    where = f"{flag} {p}" if flag else str(p)
    try:
        if p.is_dir():
            raise OutputError(where, "", "is a directory; give a file name")
    except OSError as err:
        raise OutputError(where, "", f"cannot use: {_problem(err)}") from None
    for parent in p.parents:
        try:
            if parent.exists() and not parent.is_dir():
                raise OutputError(where, "", f"{parent} is not a directory")
            if parent.is_dir():
                break
        except OSError as err:
            raise OutputError(where, "", f"cannot use: {_problem(err)}") from None


def same_file(a: str | Path, b: str | Path) -> bool:
    """``a`` and ``b`` name the same file (after symlinks; ``False`` when either is missing
    or special)."""
    if STDOUT in (str(a), str(b)):
        return False
    try:
        if os.path.exists(a) and os.path.exists(b):
            return os.path.samefile(a, b) and not is_special(a)
        return os.path.realpath(a) == os.path.realpath(b)
    except (OSError, ValueError):
        return False


def refuse_inputs(output: str | Path, inputs: Iterable[str | Path], flag: str = "") -> None:
    """Raise :class:`OutputError` when ``output`` is one of ``inputs``: writing it would
    destroy the input."""
    for p in inputs:
        if p is not None and same_file(output, p):
            where = f"{flag} {output}" if flag else str(output)
            raise OutputError(where, "", f"is an input of this command ({p}); choose another output")


def _fsync(fd: int) -> None:
    try:
        os.fsync(fd)
    except OSError as err:
        if err.errno not in _NO_FSYNC:
            raise


def _fsync_dir(folder: Path) -> None:
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        _fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _umask_mode() -> int:
    umask = os.umask(0)
    os.umask(umask)
    return 0o666 & ~umask


def _open_to_readers(folder: Path) -> None:
    """A folder made by ``mkdtemp`` (0700) with the usual permissions (0777 less umask)."""
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(folder, 0o777 & ~umask)


def write_bytes(path: str | Path, data: bytes) -> None:
    """Write ``data`` to ``path``: atomically (temp file, fsync, rename) for a regular file,
    directly for a special one, to stdout for ``-``. Raises :class:`OutputError`."""
    if str(path) == STDOUT:
        try:
            sys.stdout.flush()
            out = sys.stdout.buffer
            out.write(data)
            out.flush()
        except BrokenPipeError:  # the reader left (| head): the guard ends quietly
            raise
        except OSError as err:
            raise OutputError("<stdout>", "", f"cannot write: {_problem(err)}") from None
        return
    path = Path(path)
    if is_special(path):
        try:
            with open(path, "wb") as f:
                f.write(data)
                f.flush()
                _fsync(f.fileno())
        except OSError as err:
            raise OutputError(path, "", f"cannot write: {_problem(err)}") from None
        return
    check_target(path)
    real = Path(os.path.realpath(path))  # a symlink to a regular file: replace its target
    tmp = None
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{real.stem[:40]}-", suffix=real.suffix[:16], dir=real.parent)
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            _fsync(f.fileno())
        os.chmod(tmp, _umask_mode())
        os.replace(tmp, real)
        tmp = None
        _fsync_dir(real.parent)
    except OSError as err:
        raise OutputError(path, "", f"cannot write: {_problem(err)}") from None
    finally:
        if tmp is not None:
            Path(tmp).unlink(missing_ok=True)


def write_text(path: str | Path, text: str) -> None:
    """:func:`write_bytes` of ``text`` in UTF-8."""
    write_bytes(path, text.encode("utf-8"))


def write_text_atomic(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` so a reader never sees half a file (see :func:`write_bytes`:
    special targets are written directly). The file gets the usual permissions (0666 less
    umask)."""
    write_text(path, text)


def write_with(path: str | Path, produce: Callable[[Path], object], suffix: str = "") -> None:
    """``produce(tmp)`` writes a file (a figure, say) at the path it is given; the result
    reaches ``path`` by the rules of :func:`write_bytes` (renamed into place for a regular
    file, copied for a special one or ``-``)."""
    target = str(path)
    if target != STDOUT and not is_special(path):
        check_target(path)
        real = Path(os.path.realpath(path))
        folder, name = real.parent, real.name
    else:
        folder, name = Path(tempfile.gettempdir()), Path(target).name or "out"
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{name[:40]}-", suffix=suffix or Path(name).suffix[:16],
                                   dir=folder)
        os.close(fd)
    except OSError as err:
        raise OutputError(path, "", f"cannot write: {_problem(err)}") from None
    try:
        try:
            produce(Path(tmp))
        except OSError as err:
            raise OutputError(path, "", f"cannot write: {_problem(err)}") from None
        if target == STDOUT or is_special(path):
            write_bytes(path, Path(tmp).read_bytes())
            return
        try:
            with open(tmp, "rb+") as f:
                _fsync(f.fileno())
            os.chmod(tmp, _umask_mode())
            os.replace(tmp, real)
            _fsync_dir(real.parent)
        except OSError as err:
            raise OutputError(path, "", f"cannot write: {_problem(err)}") from None
    finally:
        Path(tmp).unlink(missing_ok=True)


def publish(folder: str | Path, writers: dict[str, Callable[[Path], object]], *,
            publication: "Publication | None" = None, names: Iterable[str] | None = None) -> list[Path]:
    """Write a run's outputs into ``folder`` together: ``writers`` maps each output name (of
    :data:`RUN_OUTPUTS`) to a function that writes it at the path it is given (a staging
    path). ``publication``: one opened before the run (it holds the lock and what the run
    staged already, such as its recording). ``names``: the set published together (default
    :data:`RUN_OUTPUTS`; an old file of the set this call does not write is removed, so pass
    ``names=tuple(writers)`` to leave the others, such as a recording made apart). Returns
    the published paths; on any error nothing is published and the previous run's files stay
    (:class:`OutputError`)."""
    pub = publication if publication is not None else Publication(folder, tuple(names or RUN_OUTPUTS))
    with pub:
        for name, write in writers.items():
            try:
                write(pub.path(name))
            except OutputError as err:
                raise OutputError(Path(folder) / name, "", err.problem) from None
            except OSError as err:
                raise OutputError(Path(folder) / name, "", f"cannot write: {_problem(err)}") from None
        return pub.commit()


def sha256_file(path: str | Path) -> str:
    """The SHA-256 of a file's bytes, read in blocks."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def save_traceback() -> str:
    """Write the traceback being handled to a new file in the temp folder; its path (or a
    note when even that fails)."""
    try:
        with tempfile.NamedTemporaryFile("w", prefix="uwcover-traceback-", suffix=".txt",
                                         delete=False) as fh:
            traceback.print_exc(file=fh)
        return fh.name
    except OSError as err:
        return f"<not saved: {_problem(err)}>"


class Publication:
    """The outputs of one run, published together, in one atomic step.

    Layout of an output folder: each output ``NAME`` is a relative symlink ``NAME ->
    .current/NAME``; ``.current`` is a symlink to the version folder ``.run-<id>`` that holds
    the files of the last published run. Publishing a run writes a new version folder, then
    replaces ``.current`` with one ``rename(2)`` (the commit point): every output flips to the
    new run at once.

    The guarantee: at every instant, and after a kill at any point (SIGKILL included), the
    outputs a reader finds in the folder (by their names, following the symlinks) are all
    the previous complete run or all the new complete run, never a mix and never half a
    file. What a killed run leaves (a staging folder, an unreferenced version folder,
    symlinks of names the current run lacks, which point at nothing and so read as absent)
    is removed by the next :class:`Publication` of that folder, before it stages anything.
    A folder written by uwcover 0.2 (plain files) is converted the same way on first use,
    without changing what it shows (each file is hard-linked, or copied, into a version
    folder before its name becomes a symlink). Outside targets (``--rrd`` elsewhere) are
    each replaced atomically, before the commit point, but not together with the folder.

    ``Publication(folder, names)`` takes the folder's lock (a second run into it is refused
    with :class:`OutputError`), recovers as above and makes a fresh staging folder inside
    ``folder``. :meth:`path` gives where to write each output (``name`` is one of ``names``,
    or an outside path: staged next to it). :meth:`commit` publishes; an output of
    ``names`` this run did not make is absent afterwards, an output of :data:`RUN_OUTPUTS`
    outside ``names`` is carried over from the previous run. :meth:`abort` (or leaving the
    ``with`` block on an error) removes the staged files: the previous run stays as it was.
    """

    def __init__(self, folder: str | Path, names: Iterable[str]):
        self.folder = Path(folder)
        self.names = tuple(names)
        self.managed = tuple(dict.fromkeys((*self.names, *RUN_OUTPUTS)))
        self._outside: dict[Path, Path] = {}   # outside target -> its staged file
        self._done = False
        self._lock_fd: int | None = None
        if not str(folder).strip():
            raise OutputError("--out ''", "", "is empty; give an output folder")
        check_target(self.folder / "x", "--out")  # the folder must be a folder (or makeable)
        try:
            self.folder.mkdir(parents=True, exist_ok=True)
        except FileExistsError:
            raise OutputError(self.folder, "", "exists and is not a directory") from None
        except OSError as err:
            raise OutputError(self.folder, "", f"cannot create the output folder: {_problem(err)}") from None
        self._lock()
        try:
            try:
                self._recover()
            except OSError as err:
                raise OutputError(self.folder, "", f"cannot tidy the output folder: {_problem(err)}") from None
            try:
                self.stage = Path(tempfile.mkdtemp(prefix=STAGING_PREFIX, dir=self.folder))
            except OSError as err:
                raise OutputError(self.folder, "", f"cannot write into the output folder: {_problem(err)}") from None
        except BaseException:
            self._unlock()
            raise

    # -- lock ---------------------------------------------------------------------------------

    def _lock(self) -> None:
        import fcntl

        lock = self.folder / LOCK
        try:
            fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o666)
        except OSError as err:
            raise OutputError(self.folder, "", f"cannot write into the output folder: {_problem(err)}") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            try:
                other = os.read(fd, 32).decode(errors="replace").strip()
            except OSError:
                other = ""
            os.close(fd)
            who = f" (pid {other})" if other.isdigit() else ""
            raise OutputError(self.folder, "", f"another run is writing into this folder{who}; "
                              "wait for it to finish or choose another --out") from None
        try:
            os.ftruncate(fd, 0)
            os.write(fd, f"{os.getpid()}\n".encode())
        except OSError:
            pass
        self._lock_fd = fd

    def _unlock(self) -> None:
        if self._lock_fd is not None:
            os.close(self._lock_fd)  # closing releases the flock; the file stays (harmless)
            self._lock_fd = None

    # -- the folder's versions ----------------------------------------------------------------

    def _current(self) -> Path | None:
        """The version folder ``.current`` names, when it is one of ours and exists."""
        try:
            target = os.readlink(self.folder / CURRENT)
        except OSError:
            return None
        version = self.folder / target
        if "/" in target or not target.startswith(VERSION_PREFIX) or not version.is_dir():
            return None
        return version

    def _ours(self, name: str) -> bool:
        """``folder/name`` is the symlink ``name -> .current/name`` this layout makes."""
        try:
            return os.readlink(self.folder / name) == f"{CURRENT}/{name}"
        except OSError:
            return False

    def _new_version(self) -> Path:
        version = Path(tempfile.mkdtemp(prefix=VERSION_PREFIX, dir=self.folder))
        _open_to_readers(version)
        return version

    def _point_current(self, version: Path) -> None:
        """The commit point: ``.current`` names ``version`` after one rename."""
        tmp = self.folder / f"{CURRENT}.{os.getpid()}.new"
        tmp.unlink(missing_ok=True)
        os.symlink(version.name, tmp)
        os.replace(tmp, self.folder / CURRENT)
        _fsync_dir(self.folder)

    def _link_name(self, name: str) -> None:
        """Make ``folder/name`` the symlink into ``.current`` (replacing what is there in one
        rename; the caller made sure the content it shows does not change)."""
        if self._ours(name):
            return
        final = self.folder / name
        if not os.path.lexists(final):
            os.symlink(f"{CURRENT}/{name}", final)
            return
        tmp = self.folder / f".{name}.{os.getpid()}.link"
        tmp.unlink(missing_ok=True)
        os.symlink(f"{CURRENT}/{name}", tmp)
        os.replace(tmp, final)

    def _recover(self) -> None:
        """Under the lock: roll forward a publication of 0.2 killed after its commit point,
        convert plain files into a version, then drop what an interrupted run left."""
        ready = self.folder / READY
        if ready.is_dir():  # uwcover 0.2's commit marker: finish moving it in, as 0.2 did
            manifest = ready / ".manifest"
            made = manifest.read_text().split("\n") if manifest.exists() else None
            if made is not None:
                self._move_in_plain(ready, [m for m in made if m])
            shutil.rmtree(ready, ignore_errors=True)
        for p in self.folder.glob(STAGING_PREFIX + "*"):
            shutil.rmtree(p, ignore_errors=True)
        self._adopt_plain_files()
        current = self._current()
        for p in self.folder.glob(VERSION_PREFIX + "*"):
            if current is None or p.name != current.name:
                shutil.rmtree(p, ignore_errors=True)
        for p in self.folder.glob(f"{CURRENT}.*.new"):
            p.unlink(missing_ok=True)
        for p in self.folder.glob(".*.link"):
            p.unlink(missing_ok=True)
        for n in self.managed:  # names the current run lacks: they read as absent already
            if self._ours(n) and not (self.folder / n).exists():
                (self.folder / n).unlink(missing_ok=True)
        _fsync_dir(self.folder)

    def _adopt_plain_files(self) -> None:
        """Outputs that are plain files (a folder of uwcover 0.2, or one a user filled) join
        the current version, each shown unchanged throughout: its bytes reach the version
        folder first (a hard link, else a copy), then its name becomes the symlink."""
        plain = [n for n in self.managed
                 if os.path.lexists(self.folder / n) and not self._ours(n)]
        if not plain:
            return
        for n in plain:
            if (self.folder / n).is_dir() or is_special(self.folder / n):
                raise OutputError(self.folder / n, "", "is not a regular file; move it away or "
                                  "choose another --out")
        version = self._current()
        if version is None:
            # A fresh version holding nothing is invisible: every name still shows its plain file.
            version = self._new_version()
            self._point_current(version)
        for n in plain:
            src = Path(os.path.realpath(self.folder / n))
            tmp = version / f".{n}.adopt"
            tmp.unlink(missing_ok=True)
            try:
                os.link(src, tmp)
            except OSError:
                shutil.copy2(src, tmp)
            os.replace(tmp, version / n)
        _fsync_dir(version)
        for n in plain:
            self._link_name(n)
        _fsync_dir(self.folder)

    def _move_in_plain(self, ready: Path, made: list[str]) -> None:
        for n in made:
            src = ready / n
            if src.exists():
                if self._ours(n):  # the name would stop following .current: one rename anyway
                    (self.folder / n).unlink()
                os.replace(src, self.folder / n)
        for n in self.names:  # an output of the set this run did not make is the old run's
            if n not in made:
                (self.folder / n).unlink(missing_ok=True)

    # -- staging ------------------------------------------------------------------------------

    def path(self, name: str | Path) -> Path:
        """Where to write the output ``name``: in the staging folder for a name of the set;
        for an outside regular path, a temp name next to it (renamed at commit); a special
        outside target (device, FIFO) is returned as it is, written directly."""
        if isinstance(name, str) and name in self.names:
            return self.stage / name
        target = Path(name)
        if is_special(target):
            return target
        check_target(target)
        try:
            target.parent.mkdir(parents=True, exist_ok=True)
        except OSError as err:
            raise OutputError(target, "", f"cannot create its folder: {_problem(err)}") from None
        if target not in self._outside:
            try:
                fd, tmp = tempfile.mkstemp(prefix=f".{target.name[:40]}-", suffix=".partial",
                                           dir=target.parent)
                os.close(fd)
            except OSError as err:
                raise OutputError(target, "", f"cannot write: {_problem(err)}") from None
            self._outside[target] = Path(tmp)
        return self._outside[target]

    def commit(self) -> list[Path]:
        """Publish every staged file; return the final paths, staged names first (in the order
        of ``names``), then outside targets. Raises :class:`OutputError` on a write error, and
        then the previous run is untouched."""
        made = [n for n in self.names if (self.stage / n).is_file()]
        try:
            self._adopt_plain_files()  # a plain file put there since the open: shown unchanged
            for p in [self.stage / n for n in made] + list(self._outside.values()):
                with open(p, "rb+") as f:
                    _fsync(f.fileno())
                os.chmod(p, _umask_mode())
            for p in self.stage.iterdir():  # a FIFO, a temp file: not part of the run
                if p.name not in made:
                    if p.is_dir() and not p.is_symlink():
                        shutil.rmtree(p)
                    else:
                        p.unlink()
            old = self._current()
            carried = [n for n in self.managed if n not in self.names and old is not None
                       and (old / n).is_file()]
            for n in carried:  # outputs made apart (a recording) stay with the new run
                try:
                    os.link(old / n, self.stage / n)
                except OSError:
                    shutil.copy2(old / n, self.stage / n)
            _fsync_dir(self.stage)
            for target, tmp in self._outside.items():
                os.replace(tmp, target)
                _fsync_dir(target.parent)
            _open_to_readers(self.stage)  # mkdtemp's 0700 would hide the outputs from others
            version = self.folder / (VERSION_PREFIX + self.stage.name[len(STAGING_PREFIX):])
            os.rename(self.stage, version)  # no reader looks here yet
            self.stage = version
            _fsync_dir(self.folder)
            for n in made + carried:  # new names point at nothing until the commit point
                self._link_name(n)
            self._point_current(version)  # the commit point
        except OSError as err:
            self.abort()
            raise OutputError(self.folder, "", f"cannot publish the run's files: {_problem(err)}") from None
        self._done = True
        try:  # the previous version and the names this run lacks; the next run redoes it
            self._recover()
        except OSError:
            pass
        self._unlock()
        return [self.folder / n for n in made] + list(self._outside)

    def abort(self) -> None:
        """Remove every staged file; the folder keeps the previous run."""
        if self._done:
            return
        self._done = True
        if self._current() != self.stage:
            shutil.rmtree(self.stage, ignore_errors=True)
        for tmp in self._outside.values():
            tmp.unlink(missing_ok=True)
        self._unlock()

    def __enter__(self) -> "Publication":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if not self._done:
            self.abort()


def referenced_files(scene) -> dict[str, Path]:
    """The files a scene references (mesh and grid files of its obstacles), keyed by the path
    relative to the scene file's folder (as the scene names them)."""
    out: dict[str, Path] = {}
    base = Path(scene.path).resolve().parent if getattr(scene, "path", None) else None
    for o in getattr(scene, "obstacles", ()):
        p = getattr(o, "path", None)
        if p is None:
            continue
        p = Path(p)
        key = os.path.relpath(p, base) if base is not None else p.name
        out[key.replace(os.sep, "/")] = p
    return out


def referenced_files_sha256(scene) -> dict[str, str]:
    """SHA-256 of every file :func:`referenced_files` names; a file that cannot be read has
    the empty digest (so it never matches a recorded one)."""
    out = {}
    for key, p in referenced_files(scene).items():
        try:
            out[key] = sha256_file(p)
        except OSError:
            out[key] = ""
    return out
