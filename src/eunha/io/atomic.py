"""Crash-safe file writing shared by snapshots and restart files.

A file is written to a hidden temporary name in the destination directory (``.<name>.tmp-<pid>``), flushed,
``fsync``'ed, renamed onto its final name with :func:`os.replace` (atomic on POSIX file systems), and the
directory is ``fsync``'ed so that the rename itself survives a power cut.  Consequences:

* a process killed at any moment (``kill -9``) never leaves a partial file under the final name; an older
  file of the same name stays intact until the new one is complete;
* the temporary names start with ``.`` and do not end in ``.hdf5``, so ``glob("snapshot_*.hdf5")`` and the
  restart search never see them; :func:`remove_stale_temporaries` deletes those of dead processes;
* every OS error during the write (``ENOSPC``, ``EACCES``, ``ENOTDIR``, ``EFBIG`` ...) is raised as the
  caller's error class with a one-line message naming the final file and the OS error, after the temporary
  file has been removed.
"""

from __future__ import annotations

import errno
import logging
import os
import re
from collections.abc import Callable
from pathlib import Path

import h5py

__all__ = [
    "OutputError",
    "atomic_file_write",
    "atomic_h5_write",
    "commit_temporaries",
    "ensure_writable_directory",
    "fsync_directory",
    "remove_stale_temporaries",
    "temporary_name",
    "write_h5_temporary",
]

log = logging.getLogger(__name__)

_TMP_RE = re.compile(r"^\.(?P<final>.+)\.tmp-(?P<pid>\d+)$")


class OutputError(Exception):
    """An output file (snapshot, restart) cannot be written or read; the message names the file."""


def temporary_name(path: Path) -> Path:
    """The hidden temporary name used while ``path`` is being written (same directory, so the rename is
    atomic)."""
    return path.with_name(f".{path.name}.tmp-{os.getpid()}")


_HDF5_ERRNO_RE = re.compile(r"errno = (\d+), error message = '([^']*)'")


def _one_line(exc: BaseException) -> str:
    """A one-line description of an I/O error: the OS error first (``No space left on device [Errno 28]``),
    then HDF5's context in brackets where h5py gives one."""
    errno_ = exc.errno if isinstance(exc, OSError) else None
    text = (exc.strerror if isinstance(exc, OSError) and exc.strerror else str(exc)) or type(exc).__name__
    m = _HDF5_ERRNO_RE.search(text)
    if not errno_ and m:
        errno_ = int(m[1])
    if errno_:
        msg = f"{os.strerror(errno_)} [Errno {errno_}]"
        head = text.split("(")[0].strip()
        if head and head != os.strerror(errno_):
            msg += f" ({' '.join(head.split())})"
        return msg
    return " ".join(text.split())


def fsync_directory(directory: Path) -> None:
    """``fsync`` a directory so that renames and unlinks in it are durable (no-op where unsupported)."""
    try:
        fd = os.open(directory, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError as exc:  # some file systems refuse fsync on directories
        if exc.errno not in (errno.EINVAL, errno.ENOTSUP, errno.EBADF):
            raise
    finally:
        os.close(fd)


def _fsync_file(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _unlink_quietly(path: Path) -> None:
    try:
        path.unlink()
    except (FileNotFoundError, NotADirectoryError):
        pass
    except OSError as exc:
        log.warning("could not remove temporary file %s: %s", path, _one_line(exc))


def write_h5_temporary(
    path: Path, writer: Callable[[h5py.File], None], error: type[Exception] = OutputError, what: str = "file"
) -> Path:
    """Write ``writer(h5file)`` into the temporary file of ``path``, flush and fsync it; return its name.

    On any failure the temporary file is removed; OS errors are raised as ``error`` naming ``path``.
    """
    path = Path(path)
    tmp = temporary_name(path)

    def fail(exc: BaseException) -> Exception:
        _unlink_quietly(tmp)
        return error(f"{path}: cannot write {what}: {_one_line(exc)}")

    try:
        f = h5py.File(tmp, "w")
    except OSError as exc:
        raise fail(exc) from None
    try:
        writer(f)
        f.flush()
    except BaseException as exc:
        # h5py reports a failed write a second time when the file is closed (RuntimeError): keep the first
        try:
            f.close()
        except (OSError, RuntimeError) as close_exc:
            log.debug("closing %s after a failed write: %s", tmp, close_exc)
        if isinstance(exc, OSError):
            raise fail(exc) from None
        _unlink_quietly(tmp)
        raise
    try:
        f.close()  # writes the remaining metadata: may fail (ENOSPC, EFBIG) as OSError or RuntimeError
        _fsync_file(tmp)
    except (OSError, RuntimeError) as exc:
        raise fail(exc) from None
    return tmp


def commit_temporaries(pairs: list[tuple[Path, Path]], error: type[Exception] = OutputError,
                       what: str = "file") -> None:
    """Rename each ``(temporary, final)`` pair in the given order, then fsync the directories.

    If a rename fails, the temporaries not yet renamed are removed and ``error`` is raised.
    """
    done = 0
    try:
        for tmp, final in pairs:
            os.replace(tmp, final)
            done += 1
    except OSError as exc:
        for tmp, _ in pairs[done:]:
            _unlink_quietly(tmp)
        raise error(f"{pairs[done][1]}: cannot write {what}: {_one_line(exc)}") from None
    for directory in sorted({final.parent for _, final in pairs}):
        try:
            fsync_directory(directory)
        except OSError as exc:
            raise error(f"{directory}: cannot sync the directory after writing {what}: {_one_line(exc)}") from None


def atomic_h5_write(path: str | os.PathLike, writer: Callable[[h5py.File], None],
                    error: type[Exception] = OutputError, what: str = "file") -> None:
    """Call ``writer(h5file)`` on a temporary file next to ``path`` and rename it onto ``path`` (see the module
    docstring).  Raises ``error`` (with the temporary file removed) on any OS error; other exceptions raised by
    ``writer`` propagate unchanged, also with the temporary removed and ``path`` untouched."""
    path = Path(path)
    tmp = write_h5_temporary(path, writer, error, what)
    commit_temporaries([(tmp, path)], error, what)


def _pid_alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def remove_stale_temporaries(directory: str | os.PathLike, final_pattern: str = r".*") -> list[Path]:
    """Delete temporary files left in ``directory`` by writers that were killed (their process id no longer
    runs) and whose final name matches the regular expression ``final_pattern``.  Returns what was removed."""
    directory = Path(directory)
    removed = []
    if not directory.is_dir():
        return removed
    pattern = re.compile(final_pattern)
    for p in directory.iterdir():
        m = _TMP_RE.match(p.name)
        if m is None or not pattern.fullmatch(m["final"]):
            continue
        if _pid_alive(int(m["pid"])):
            continue
        _unlink_quietly(p)
        removed.append(p)
        log.info("removed %s, a temporary file left by an interrupted write", p)
    return removed


def ensure_writable_directory(directory: str | os.PathLike, *, needed_bytes: int = 0,
                              error: type[Exception] = OutputError, what: str = "output") -> Path:
    """Create ``directory`` if needed and check, by writing and removing a small probe file, that files can
    be created in it; with ``needed_bytes`` also check the free space.  For start-up checks, so that a run
    fails before any work rather than at its first output.  Raises ``error`` with a one-line message."""
    directory = Path(directory)
    try:
        directory.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise error(f"{directory}: cannot create the {what} directory: {_one_line(exc)}") from None
    if not directory.is_dir():
        raise error(f"{directory}: the {what} directory is not a directory")
    probe = directory / f".eunha-write-probe.tmp-{os.getpid()}"
    try:
        with open(probe, "wb") as fh:
            fh.write(b"eunha")
            fh.flush()
            os.fsync(fh.fileno())
    except OSError as exc:
        _unlink_quietly(probe)
        raise error(f"{directory}: cannot write to the {what} directory: {_one_line(exc)}") from None
    _unlink_quietly(probe)
    if needed_bytes > 0:
        import shutil

        free = shutil.disk_usage(directory).free
        if free < needed_bytes:
            raise error(
                f"{directory}: not enough free space for the {what} files: {free / 2**20:.1f} MiB free, "
                f"{needed_bytes / 2**20:.1f} MiB needed"
            )
    return directory


def atomic_file_write(path: str | os.PathLike, write: Callable[[Path], None], error: type[Exception] = ValueError,
                      suffix: str = "") -> None:
    """Write a small file (a table, a figure, an ``.npz``) by ``write(temporary_path)`` and rename it onto
    ``path``; an OS error removes the temporary file and raises ``error("<path>: cannot write: <reason>")``.
    ``suffix`` is appended to the temporary name for writers that choose the format by extension
    (``numpy.savez`` appends ``.npz`` otherwise).  No fsync: for analysis outputs, not snapshots."""
    out = Path(path)
    tmp = out.with_name(f".{out.name}.tmp-{os.getpid()}{suffix}")
    try:
        write(tmp)
        os.replace(tmp, out)
    except OSError as exc:
        raise error(f"{out}: cannot write: {exc.strerror or exc}") from None
    finally:
        if tmp.exists():
            tmp.unlink()
