"""The spill: live mode's record on disk while the run goes on (docs/live.md, "The record").

A spill is one file: a line ``HYDROLOG-SPILL 1``, one line of JSON that describes the rows
(``columns``, ``dtype``: little-endian float64, ``rig``, ``period`` s, ``start_time`` s since
the epoch, ``meta``: what the record's LogMeta.extra will carry -- bus, DBC, controller), then
the rows themselves, raw, one after the other (``len(columns) * 8`` bytes each).  It is
written as the run goes (:class:`Spill`, fed by :class:`hydrolog.trace.TraceRecorder`), so a
process killed at any moment leaves every row written so far; a row cut in half by the kill
is left out on reading (:func:`read_spill`, with a warning).  Nothing in it is tied to this
machine's memory layout but the byte order, which the header names.

:class:`Spill` writes with ``os.write`` (the rows are the kernel's as soon as it returns: a
``kill -9`` or the OOM killer loses nothing written) and a thread of its own calls ``fsync``
every :data:`SYNC_S` seconds (a power cut loses at most that much), off the loop's thread.
"""

from __future__ import annotations

import json
import os
import tempfile
import threading
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterator, Mapping, Sequence

import numpy as np
import pandas as pd

from hydrolog.errors import LogReadError, LogWriteError
from hydrolog.io.log import Log, LogMeta

MAGIC = b"HYDROLOG-SPILL 1\n"
SUFFIX = ".spill"
#: the rows' type on disk, whatever the machine's byte order
DTYPE = np.dtype("<f8")
#: s of wall time between two fsyncs of an open spill
SYNC_S = 2.0
#: s of samples between two writes of the recorded rows (TraceRecorder's flush)
FLUSH_S = 1.0
#: rows read from a spill at a time (about 2 MB at 30 columns)
BLOCK_ROWS = 8192


def spill_path_for(output: Path | None) -> Path:
    """A fresh spill file's path (created empty, so no other run takes it): beside ``output``
    as ``<name>.XXXXXXXX.spill``, or, with no output, in the system's temporary folder as
    ``hydrolog-live.XXXXXXXX.spill``."""
    if output is None:
        folder, prefix = Path(tempfile.gettempdir()), "hydrolog-live."
    else:
        folder, prefix = output.parent, output.name + "."
    try:
        fd, name = tempfile.mkstemp(prefix=prefix, suffix=SUFFIX, dir=folder)
    except OSError as err:
        raise LogWriteError(f"{folder}: cannot create the live record's spill file: {err.strerror or err}") from err
    os.close(fd)
    return Path(name)


class Spill:
    """A spill file open for appending rows.

    Parameters
    ----------
    path : Path of the file (truncated and written from the start)
    columns : the rows' column names
    header : JSON-able: ``rig``, ``period``, ``start_time``, ``meta`` (see the module docstring)
    sync_s : s of wall time between fsyncs (None: no fsync thread)
    """

    def __init__(self, path, columns: Sequence[str], header: Mapping[str, Any], *, sync_s: float | None = SYNC_S):
        self.path = Path(path)
        self.columns = tuple(columns)
        self.rows = 0
        head = {"columns": list(self.columns), "dtype": DTYPE.str, **dict(header)}
        try:
            self._fd = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
            self._write(MAGIC + json.dumps(head, default=str).encode() + b"\n")
            os.fsync(self._fd)
        except OSError as err:
            raise LogWriteError(f"{self.path}: cannot write the live record's spill: {err.strerror or err}") from err
        self._lock = threading.Lock()
        self._closed = threading.Event()
        self._sync_error: OSError | None = None
        self._syncer = None
        if sync_s is not None:
            self._syncer = threading.Thread(target=self._sync_every, args=(sync_s,), daemon=True,
                                            name="hydrolog-spill-sync")
            self._syncer.start()

    def _write(self, data) -> None:
        view = memoryview(data).cast("B")
        while view:
            view = view[os.write(self._fd, view):]

    def _sync_every(self, seconds: float) -> None:
        while not self._closed.wait(seconds):
            with self._lock:
                if self._closed.is_set():
                    return
                try:
                    os.fsync(self._fd)
                except OSError as err:
                    self._sync_error = err
                    return

    def append(self, rows: np.ndarray) -> None:
        """Write ``rows`` (shape (k, len(columns)), float64, C-contiguous) at the end."""
        if self._sync_error is not None:
            err, self._sync_error = self._sync_error, None
            raise LogWriteError(f"{self.path}: cannot sync the live record's spill: {err.strerror or err}")
        if not len(rows):
            return
        if DTYPE != rows.dtype:
            rows = rows.astype(DTYPE)
        try:
            self._write(np.ascontiguousarray(rows))
        except OSError as err:
            raise LogWriteError(f"{self.path}: cannot write the live record's spill: {err.strerror or err}") from err
        self.rows += len(rows)

    def close(self) -> None:
        """Sync and close the file (it stays on disk: :meth:`remove` once the log is written)."""
        if self._closed.is_set():
            return
        with self._lock:
            self._closed.set()
            try:
                os.fsync(self._fd)
            except OSError:
                pass
            os.close(self._fd)
        if self._syncer is not None:
            self._syncer.join()

    def remove(self) -> None:
        """Close and delete the file."""
        self.close()
        self.path.unlink(missing_ok=True)


# ====================================================================== reading


@dataclass(frozen=True)
class SpillInfo:
    """A spill's header and where its rows are: ``columns``, ``header`` (the JSON), ``offset``
    (byte of the first row), ``rows`` (whole rows on disk), ``partial`` (bytes of a row cut
    short at the end)."""

    path: Path
    columns: tuple[str, ...]
    header: Mapping[str, Any]
    offset: int
    rows: int
    partial: int

    @property
    def warnings(self) -> tuple[str, ...]:
        if not self.partial:
            return ()
        return (f"{self.path}: the last row was cut short ({self.partial} of {len(self.columns) * DTYPE.itemsize} "
                f"bytes: the run was stopped while writing it); read up to row {self.rows}",)


def spill_info(path) -> SpillInfo:
    """Read a spill's header.

    Raises
    ------
    LogReadError
        The file cannot be read, is not a spill, or its header is damaged (naming the file).
    """
    p = Path(path)
    try:
        with open(p, "rb") as f:
            magic = f.readline(len(MAGIC))
            if magic != MAGIC:
                raise LogReadError(f"{p}: not a hydrolog live spill (it does not start with {MAGIC.strip().decode()!r})")
            line = f.readline(1 << 20)
            offset = f.tell()
        size = p.stat().st_size
    except OSError as err:
        raise LogReadError(f"{p}: {err.strerror or err}") from err
    try:
        head = json.loads(line)
        columns = tuple(str(c) for c in head["columns"])
        dtype = np.dtype(head["dtype"])
    except (ValueError, KeyError, TypeError) as err:
        raise LogReadError(f"{p}: damaged spill header: {err}") from err
    if not line.endswith(b"\n") or not columns or dtype != DTYPE:
        raise LogReadError(f"{p}: damaged spill header (columns {len(columns)}, dtype {head.get('dtype')!r})")
    width = len(columns) * DTYPE.itemsize
    rows, partial = divmod(size - offset, width)
    return SpillInfo(p, columns, head, offset, rows, partial)


def iter_spill(info: SpillInfo, rows: int | None = None) -> Iterator[np.ndarray]:
    """The spill's whole rows, ``rows`` (default :data:`BLOCK_ROWS`) at a time: arrays of
    shape (k, len(columns))."""
    width = len(info.columns)
    rows = rows or BLOCK_ROWS
    try:
        with open(info.path, "rb") as f:
            f.seek(info.offset)
            left = info.rows
            while left:
                k = min(rows, left)
                block = np.fromfile(f, dtype=DTYPE, count=k * width)
                if block.size != k * width:
                    raise LogReadError(f"{info.path}: the spill shrank while it was read")
                left -= k
                yield block.reshape(k, width).astype(float, copy=False)
    except OSError as err:
        raise LogReadError(f"{info.path}: {err.strerror or err}") from err


def read_spill(path) -> tuple[SpillInfo, np.ndarray]:
    """(header, every whole row as one array (N, len(columns)))."""
    info = spill_info(path)
    blocks = list(iter_spill(info, rows=max(info.rows, 1)))
    return info, blocks[0] if blocks else np.zeros((0, len(info.columns)))


# ====================================================================== the spill as a log


def record_frame(table: np.ndarray, columns: Sequence[str]) -> pd.DataFrame:
    """The record's frame: ``table`` (N, len(columns)) without its columns that hold no value
    at all (``usent`` when observing only, ...); every column when there is no row."""
    frame = pd.DataFrame(table, columns=list(columns))
    return frame.dropna(axis=1, how="all") if len(frame) else frame


def value_counts(info: SpillInfo) -> np.ndarray:
    """Each column's count of values (not NaN) over the spill's rows, shape (len(columns),)
    (one pass over the file)."""
    counts = np.zeros(len(info.columns), int)
    for block in iter_spill(info):
        counts += (~np.isnan(block)).sum(0)
    return counts


def kept_columns(info: SpillInfo) -> list[str]:
    """The columns :func:`record_frame` keeps of the spill's rows (one pass over the file)."""
    if not info.rows:
        return list(info.columns)
    return [c for c, k in zip(info.columns, value_counts(info)) if k]


def spill_topics(path) -> list:
    """The spill's columns with their counts of values (not NaN), for ``hydrolog inspect``."""
    from hydrolog.io.rosmsg import TopicInfo

    info = spill_info(path)
    return [TopicInfo(c, "column", int(k)) for c, k in zip(info.columns, value_counts(info))]


def read_spill_log(path, channel_map=None) -> Log:
    """A spill as a log (``hydrolog convert RUN.csv.XXXXXXXX.spill -o RUN.csv``, the way back
    from a run that died hard): the rows written, the header's rig, period, start time and
    meta; ``meta.extra["live"]["recovered"]`` says it.  ``channel_map`` is not used (the
    columns are hydrolog's own)."""
    info, table = read_spill(path)
    head = info.header
    extra = {"kind": "live", "events": [], **dict(head.get("meta") or {}),
             "live": {"recovered": True, "samples": info.rows, "spill": str(info.path)}}
    meta = LogMeta(start_time=head.get("start_time"), source=str(info.path), format="spill",
                   rig=head.get("rig"), sample_period=head.get("period"), warnings=info.warnings, extra=extra)
    return Log(record_frame(table, info.columns), meta)
