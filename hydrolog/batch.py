"""Batch reprocessing: many logs, one summary row each, in parallel processes or on Dask.

``run_batch(inputs, config)`` expands files, folders and glob patterns into logs
(:func:`hydrolog.io.inputs.expand_inputs`), runs :func:`process_one` on each (estimate + replay -> summary row,
:func:`hydrolog.pipeline.summarize_path`) in a :class:`concurrent.futures.ProcessPoolExecutor`
with ``config.jobs`` workers, or on a Dask distributed cluster when ``config.dask_address``
is set (``dask`` is imported only then: the optional extra ``hydrolog[dask]``).  A log that
fails is captured with its error and the others go on.  :func:`write_batch` writes
``summary.csv`` and ``summary.json`` atomically (:mod:`hydrolog.io.atomic`), once, at the
end: a batch killed half-way leaves the previous summary (or none), never half of one.

An interrupted batch keeps what it finished: with a :class:`Journal` (``hydrolog batch`` keeps
one as ``DIR/summary.partial.jsonl``) every good row is appended, flushed and synced as its log
finishes, and a rerun over the same inputs with the same options takes those rows back instead
of computing them again (a log whose size or modification time changed is computed again;
failed logs are always retried).  The journal is removed once the summary is written.

The rows do not depend on where they were computed: the same inputs give the same rows with
``-j 1``, ``-j N`` or Dask (timing is kept apart, in ``BatchItem.seconds``).
"""

from __future__ import annotations

import json
import os
import time
import traceback
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Callable, Iterable, Iterator, Mapping, Sequence

import pandas as pd

from hydrolog.errors import ConfigError, HydrologError, LogWriteError
from hydrolog.io.atomic import write_text_atomic
from hydrolog.io.inputs import expand_inputs
from hydrolog.metrics.summary import check_row, known_keys, parse_fail_if
from hydrolog.pipeline import summarize_path
from hydrolog.report.render import dumps_json


@dataclass(frozen=True)
class RunOptions:
    """How each log is processed (picklable: it travels to worker processes).

    rig : rig file path or recipe name; controller : controller replayed over the log (None:
    the one the log names in its metadata, else "diarc"); channel_map : map file for
    non-canonical logs, or None
    """

    rig: str = "lab4dof"
    controller: str | None = None
    channel_map: str | None = None


@dataclass(frozen=True)
class BatchConfig:
    """jobs : worker processes (1: in this process); fail_if : ``--fail-if`` expressions;
    dask_address : scheduler address (``tcp://host:8786``), or None for local processes;
    dask_timeout : s to wait for the scheduler."""

    jobs: int = 1
    fail_if: tuple[str, ...] = ()
    dask_address: str | None = None
    dask_timeout: float = 10.0
    run: RunOptions = field(default_factory=RunOptions)


@dataclass(frozen=True)
class BatchItem:
    """One log's outcome: ``row`` (summary row) or ``error`` (one line naming the file)."""

    index: int
    path: str
    row: Mapping[str, Any] | None = None
    error: str | None = None
    seconds: float = 0.0
    resumed: bool = False  # the row came from the journal of an interrupted run

    @property
    def ok(self) -> bool:
        return self.error is None


@dataclass(frozen=True)
class BatchResult:
    """Every item in input order, and the ``--fail-if`` outcomes on the good rows."""

    items: tuple[BatchItem, ...]
    triggers: tuple = ()
    skipped: tuple = ()  # (path, reason) of inputs that are no log at all

    @property
    def failures(self) -> list[BatchItem]:
        return [it for it in self.items if not it.ok]

    @property
    def triggered(self) -> list:
        return [t for t in self.triggers if t.triggered]

    @property
    def rows(self) -> list[Mapping[str, Any]]:
        return [it.row for it in self.items if it.ok]

    def to_frame(self) -> pd.DataFrame:
        """One row per good log (summary.csv)."""
        return pd.DataFrame(self.rows)

    def to_dict(self) -> dict[str, Any]:
        """summary.json: rows, failures and --fail-if outcomes; nothing timing-dependent."""
        return {"n_inputs": len(self.items), "n_ok": len(self.rows), "n_failed": len(self.failures),
                "rows": self.rows,
                "failures": [{"path": it.path, "error": it.error} for it in self.failures],
                "skipped": [{"path": p, "reason": r} for p, r in self.skipped],
                "fail_if": [t.to_dict() for t in self.triggers]}


# ------------------------------------------------------------------ the work of one log


def process_one(index: int, path: str, options: RunOptions) -> BatchItem:
    """Summarise one log; any error becomes ``BatchItem.error`` (one line, naming the file)."""
    t0 = time.perf_counter()
    try:
        summary, _ = summarize_path(path, options.rig, controller=options.controller,
                                    channel_map=options.channel_map, want_trace=False)
        return BatchItem(index, str(path), row=summary.row(), seconds=time.perf_counter() - t0)
    except HydrologError as err:
        msg = " ".join(str(err).split())
        if str(path) not in msg:
            msg = f"{path}: {msg}"
        return BatchItem(index, str(path), error=msg, seconds=time.perf_counter() - t0)
    except Exception as err:  # a bug on one log must not stop the others; say what it was
        last = traceback.extract_tb(err.__traceback__)[-1]
        msg = (f"{path}: internal error {type(err).__name__}: {' '.join(str(err).split())} "
               f"(at {Path(last.filename).name}:{last.lineno})")
        return BatchItem(index, str(path), error=msg, seconds=time.perf_counter() - t0)


Worker = Callable[[int, str, RunOptions], BatchItem]


def iter_local(paths: Sequence[str], options: RunOptions, jobs: int = 1,
               worker: Worker = process_one) -> Iterator[BatchItem]:
    """Items in completion order, from ``jobs`` processes (or this process when jobs == 1)."""
    if jobs <= 1 or len(paths) <= 1:
        for i, p in enumerate(paths):
            yield worker(i, p, options)
        return
    with ProcessPoolExecutor(max_workers=min(jobs, len(paths))) as pool:
        futures = {pool.submit(worker, i, p, options): i for i, p in enumerate(paths)}
        try:
            for fut in as_completed(futures):
                i = futures[fut]
                try:
                    yield fut.result()
                except Exception as err:  # the worker process itself died
                    yield BatchItem(i, paths[i], error=f"{paths[i]}: worker failed: {type(err).__name__}: {err}")
        finally:
            for fut in futures:
                fut.cancel()


def iter_dask(paths: Sequence[str], options: RunOptions, address,
              worker: Worker = process_one, timeout: float = 10.0) -> Iterator[BatchItem]:
    """The same work on a Dask distributed cluster (``address``: a scheduler address or a
    ``distributed`` cluster object).  Needs the optional extra ``hydrolog[dask]``."""
    try:
        from distributed import Client, as_completed as dask_completed
    except ImportError as err:
        raise ConfigError("--dask needs Dask distributed: pip install 'hydrolog[dask]'") from err
    try:
        client = Client(address, set_as_default=False, timeout=timeout)
    except (OSError, TimeoutError, ValueError) as err:
        raise ConfigError(f"--dask {address}: cannot reach the scheduler: {err}") from err
    try:
        futures = [client.submit(worker, i, p, options, pure=False, key=f"hydrolog-batch-{i}-{os.getpid()}-{time.time_ns()}")
                   for i, p in enumerate(paths)]
        index = {f.key: i for i, f in enumerate(futures)}
        for fut in dask_completed(futures, loop=client.loop):
            i = index[fut.key]
            try:
                yield fut.result()
            except Exception as err:  # the task itself failed on the worker
                yield BatchItem(i, paths[i], error=f"{paths[i]}: dask task failed: {type(err).__name__}: {err}")
    finally:
        client.close()


# ------------------------------------------------------------------ resuming an interrupted batch


def _stamp(path: str) -> list[int]:
    """[bytes, newest modification ns] of a log file, or of every file in a bag folder."""
    p = Path(path)
    files = [p] if not p.is_dir() else [Path(d) / f for d, _, fs in os.walk(p) for f in fs]
    st = [f.stat() for f in files]
    return [sum(s.st_size for s in st), max((s.st_mtime_ns for s in st), default=0)]


def _json_default(v):
    if hasattr(v, "item"):  # numpy scalars
        return v.item()
    if isinstance(v, tuple):
        return list(v)
    raise TypeError(f"{type(v).__name__} is not JSON")


#: the journal ``hydrolog batch`` keeps beside the summary until the summary is written
PARTIAL_NAME = "summary.partial.jsonl"


class Journal:
    """The good rows of a batch, one JSON line each as its log finishes, so that a rerun
    resumes where an interrupted batch stopped.

    path : the journal file (``DIR/summary.partial.jsonl``);  options : the RunOptions of this
    run (a journal of other options, or of another rig file's contents, is not reused);
    restart : ignore an existing journal.
    """

    VERSION = 1

    def __init__(self, path, options: RunOptions, restart: bool = False):
        self.path = Path(path)
        self.header = {"hydrolog_batch_journal": self.VERSION,
                       "options": {"rig": options.rig, "controller": options.controller,
                                   "channel_map": options.channel_map},
                       "files": {name: _stamp(v) for name, v in (("rig", options.rig), ("map", options.channel_map))
                                 if v and Path(v).exists()}}
        self._resumable = False  # the file on disk is this run's journal: append to it
        self.rows: dict[str, tuple[list[int], Mapping[str, Any]]] = {} if restart else self._load()
        self._fh = None

    def _load(self) -> dict:
        try:
            lines = self.path.read_text().splitlines()
        except (OSError, UnicodeDecodeError):
            return {}
        rows = {}
        try:
            if not lines or json.loads(lines[0]) != self.header:
                return {}
        except ValueError:
            return {}
        self._resumable = True
        for ln in lines[1:]:
            try:
                rec = json.loads(ln)
                rows[rec["path"]] = (rec["stamp"], rec["row"])
            except (ValueError, KeyError, TypeError):  # the line being written when it was killed
                continue
        return rows

    def done(self, path: str) -> Mapping[str, Any] | None:
        """The row recorded for ``path``, if its file is unchanged since."""
        key = os.path.abspath(path)
        if key not in self.rows:
            return None
        stamp, row = self.rows[key]
        try:
            return row if stamp == _stamp(path) else None
        except OSError:
            return None

    def record(self, item: BatchItem) -> None:
        """Append ``item``'s row (good items only), flushed to disk before returning."""
        if not item.ok:
            return
        try:
            if self._fh is None and self._resumable:
                self._fh = open(self.path, "a+", encoding="utf-8")
                self._fh.seek(0, os.SEEK_END)
                if self._fh.tell():  # a line cut short by the kill: end it, it is skipped on reading
                    self._fh.seek(self._fh.tell() - 1)
                    if self._fh.read(1) != "\n":
                        self._fh.write("\n")
            elif self._fh is None:
                self._fh = open(self.path, "w", encoding="utf-8")
                self._write(self.header)
            self._write({"path": os.path.abspath(item.path), "stamp": _stamp(item.path), "row": item.row})
        except OSError as err:
            raise LogWriteError(f"{self.path}: {err.strerror or err}") from err

    def _write(self, obj) -> None:
        self._fh.write(json.dumps(obj, default=_json_default) + "\n")
        self._fh.flush()
        os.fsync(self._fh.fileno())

    def close(self, finished: bool) -> None:
        """Close; a ``finished`` batch (its summary written) removes the journal."""
        if self._fh is not None:
            self._fh.close()
            self._fh = None
        if finished:
            self.path.unlink(missing_ok=True)


def run_batch(inputs: Iterable[str | os.PathLike], config: BatchConfig = BatchConfig(),
              on_item: Callable[[BatchItem, int, int], None] | None = None,
              worker: Worker = process_one,
              on_start: Callable[[list[str]], None] | None = None,
              journal: Journal | None = None) -> BatchResult:
    """Process every log the inputs name; call ``on_start(paths)`` once the inputs are
    expanded and ``on_item(item, done, total)`` as each log finishes.  With a ``journal``,
    logs it holds a row for are not computed again (their items have ``resumed`` set) and
    every new good row is recorded in it as soon as it is made.

    Returns
    -------
    BatchResult
        Items in input order, and the ``--fail-if`` outcomes of each good row.
    """
    exprs = [parse_fail_if(e, known_keys()) for e in config.fail_if]
    for e in exprs:
        if e.delta:
            raise ConfigError(f"--fail-if '{e.text}': a signed threshold is a change between two runs; "
                              f"use it with 'hydrolog compare'")
    skipped: list = []
    paths = [str(p) for p in expand_inputs(inputs, skipped=skipped)]
    if on_start is not None:
        on_start(paths)
    items: list[BatchItem] = []
    todo = list(range(len(paths)))
    if journal is not None:
        todo = []
        for i, p in enumerate(paths):
            row = journal.done(p)
            if row is None:
                todo.append(i)
            else:
                items.append(BatchItem(i, p, row=row, resumed=True))
                if on_item is not None:
                    on_item(items[-1], len(items), len(paths))
    sub_paths = [paths[i] for i in todo]
    if not sub_paths:
        it = iter(())
    elif config.dask_address:
        it = iter_dask(sub_paths, config.run, config.dask_address, worker, timeout=config.dask_timeout)
    else:
        it = iter_local(sub_paths, config.run, config.jobs, worker)
    for item in it:
        item = replace(item, index=todo[item.index])
        if journal is not None:
            journal.record(item)
        items.append(item)
        if on_item is not None:
            on_item(item, len(items), len(paths))
    items.sort(key=lambda x: x.index)
    triggers = []
    for item in items:
        if item.ok:
            triggers += check_row(exprs, item.row, run=str(item.row.get("name", item.path)))
    return BatchResult(tuple(items), tuple(triggers), tuple(skipped))


def write_batch(result: BatchResult, out_dir) -> tuple[Path, Path]:
    """Write ``summary.csv`` (one row per good log) and ``summary.json``, each atomically
    (``out_dir`` is created if missing)."""
    out = Path(out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise LogWriteError(f"{out}: {err.strerror or err}") from err
    frame = result.to_frame()
    csv = write_text_atomic(out / "summary.csv", frame.to_csv(index=False, float_format="%.17g"))
    js = write_text_atomic(out / "summary.json", dumps_json(result.to_dict()))
    return csv, js
