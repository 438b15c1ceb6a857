"""The one write-then-rename of hydrolog: nothing half-written ever carries an output's name.

Every writer -- the log writers of :mod:`hydrolog.io`, the report, batch and study files, rig
files -- goes through :func:`atomic_file` (a file) or :func:`atomic_folder` (a folder such as a
ROS 2 bag).  Both write under the final name inside a private hidden folder beside the output
(``.NAME.XXXXXX/NAME``: a fresh name, the writer's suffix kept, nothing there to collide with),
flush it to disk (``fsync``), rename it over the output (``os.replace``, atomic on one file
system) and sync the folder, so that a process killed at any moment leaves either the old
output or the new one, never half of one.  The policy is the same everywhere: the output's
folder must exist (commands that own a folder, such as ``report -o DIR``, create it first);
any OSError becomes a :class:`~hydrolog.errors.LogWriteError` naming the output.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from contextlib import contextmanager
from pathlib import Path
from typing import Callable, Iterator

from hydrolog.errors import HydrologError, LogWriteError


def _private_dir(path: Path) -> Path:
    folder = path.parent
    if not folder.is_dir():
        what = "is not a folder" if folder.exists() else "does not exist"
        raise LogWriteError(f"{path}: folder {folder} {what}")
    try:
        return Path(tempfile.mkdtemp(prefix=f".{path.name}.", dir=folder))
    except OSError as err:
        raise LogWriteError(f"{path}: cannot write in folder {folder}: {err.strerror or err}") from err


def _fsync_one(p: Path) -> None:
    fd = os.open(p, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _fsync_tree(path: Path) -> None:
    """Flush the file ``path``, or every file and folder of the written folder ``path``, to disk."""
    if not path.is_dir():
        _fsync_one(path)
        return
    for d, _, files in os.walk(path):
        for f in files:
            _fsync_one(Path(d) / f)
        _fsync_one(Path(d))


@contextmanager
def _staged(path, finish: Callable[[Path, Path], None]) -> Iterator[Path]:
    path = Path(path)
    work = _private_dir(path)
    tmp = work / path.name
    try:
        yield tmp
        if not tmp.exists():
            raise LogWriteError(f"{path}: the writer wrote nothing")
        _fsync_tree(tmp)
        finish(tmp, path)
        _fsync_one(path.parent)  # the rename itself
    except HydrologError:
        raise
    except OSError as err:
        raise LogWriteError(f"{path}: {err.strerror or err}") from err
    finally:
        shutil.rmtree(work, ignore_errors=True)


@contextmanager
def atomic_file(path) -> Iterator[Path]:
    """Yield a temporary path for the file ``path``; when the block ends cleanly, rename it
    over ``path``.

    The temporary path has ``path``'s own name (in a private folder beside it), so writers
    that choose the format from the suffix (python-can) see the right one.  On any failure
    the temporary is removed and ``path`` is left as it was.

    Raises
    ------
    LogWriteError
        The folder is missing or not writable, ``path`` is a folder, or the write failed.
    """
    def finish(tmp: Path, final: Path) -> None:
        if final.is_dir():
            raise LogWriteError(f"{final}: is a folder; not replacing it with a file")
        os.replace(tmp, final)

    with _staged(path, finish) as tmp:
        yield tmp


@contextmanager
def atomic_folder(path, replaceable: Callable[[Path], bool] = lambda p: False,
                  what: str = "folder") -> Iterator[Path]:
    """Yield a temporary path for the folder ``path`` (not created: the writer makes it);
    when the block ends cleanly, it takes ``path``'s place.

    An existing ``path`` is replaced only when ``replaceable(path)`` says so (a ROS 2 bag
    folder is replaced by a ROS 2 bag, never anything else): it is moved aside first, the new
    folder renamed in, and the old one removed, so that ``path`` is missing only between two
    renames.

    Raises
    ------
    LogWriteError
        ``path`` exists and is not ``replaceable``; the folder is not writable; the write failed.
    """
    def finish(tmp: Path, final: Path) -> None:
        if not final.exists():
            os.replace(tmp, final)
            return
        if not (final.is_dir() and replaceable(final)):
            raise LogWriteError(f"{final}: exists and is not a {what}; not overwriting it")
        old = tmp.with_name(tmp.name + ".old")
        os.replace(final, old)
        os.replace(tmp, final)

    with _staged(path, finish) as tmp:
        yield tmp


def write_bytes_atomic(path, data: bytes) -> Path:
    """Write ``data`` to the file ``path`` through :func:`atomic_file`; returns ``path``."""
    with atomic_file(path) as tmp:
        tmp.write_bytes(data)
    return Path(path)


def write_text_atomic(path, text: str) -> Path:
    """Write ``text`` (UTF-8) to the file ``path`` through :func:`atomic_file`; returns ``path``."""
    return write_bytes_atomic(path, text.encode("utf-8"))
