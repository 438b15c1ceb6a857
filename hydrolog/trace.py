"""One trace recorder: the per-sample columns that the estimator, replay, live mode and the
simulator record, named and laid out in one place.

A trace is a :class:`hydrolog.io.Log` with more columns than a recorded log: what the core
computed at each sample.  Every column name is defined here, once:

===========================  ======  =================================================
columns                      unit    what
===========================  ======  =================================================
``t``                        s       the sample's time
``q1..n``, ``qref1..n``      rad     what the controller saw (a :class:`hydrolog.step.Sample`)
``pa1..n``, ``pb1..n``, ps   Pa
``u1..n``                    V       the command the controller gave (or the log recorded)
``ucmd1..n``                 V       the command a controller gives on replaying a log
``usent1..n``                V       what went on the bus (saturated, rate limited, quantized)
``m_hat``, ``m_lo, m_hi``    kg      the payload estimate and its 95 % interval
``theta_<name>``             SI      every parameter estimate (``rig.arm.param_names``)
``excitation``               -       the payload's excitation figure, 0..1
``m_true``                   kg      the true payload (simulated logs)
``loop_ms``                  ms      decode + step + encode of that sample (live mode)
===========================  ======  =================================================

:class:`TraceRecorder` keeps the rows in numpy blocks (preallocated when the length is known,
else growing in chunks; no per-sample dicts) or, spilling (:meth:`~TraceRecorder.spill_to`),
hands every finished row to a sink (live mode's spill file, :mod:`hydrolog.io.spill`) and
keeps one chunk in memory; it fills a row from a Sample
(:meth:`~TraceRecorder.put_sample`) or from an estimator's state
(:meth:`~TraceRecorder.put_estimate`, any :class:`hydrolog.step.Estimator`), and gives the
columns back as arrays (:meth:`~TraceRecorder.block`) or a DataFrame.
:func:`trace_log` puts recorded columns beside a log's own.
"""

from __future__ import annotations

from typing import Iterable, Mapping, Sequence

import numpy as np
import pandas as pd

from hydrolog.io.log import Log, joint_columns

#: blocks of one column per joint, in the order a trace lists them
JOINT_BLOCKS = ("q", "pa", "pb", "qref", "u", "ucmd", "usent")
#: blocks of one column
SCALAR_BLOCKS = ("t", "ps", "m_hat", "m_lo", "m_hi", "excitation", "m_true", "loop_ms")
#: the estimator's columns (``theta`` is one column per parameter: ``theta_<name>``)
ESTIMATE_BLOCKS = ("m_hat", "m_lo", "m_hi", "theta", "excitation")
#: what a Sample holds (``ps`` only when measured)
SAMPLE_BLOCKS = ("t", "q", "pa", "pb", "ps", "qref")


def block_columns(block: str, n: int, param_names: Sequence[str] = ()) -> list[str]:
    """Column names of ``block``: ``q`` -> q1..qn, ``theta`` -> theta_<name>, else the name."""
    if block in JOINT_BLOCKS:
        return joint_columns(block, n)
    if block == "theta":
        return [f"theta_{nm}" for nm in param_names]
    if block in SCALAR_BLOCKS:
        return [block]
    raise ValueError(f"unknown trace block '{block}'")


class TraceRecorder:
    """Rows of fixed width, laid out by named blocks.

    Parameters
    ----------
    blocks : the blocks recorded, in column order (see the module's table)
    n : joints
    param_names : the parameters' names (for ``theta``)
    capacity : rows preallocated (a log's length); None: grow in chunks of ``chunk`` rows
    fill : the value of a cell nobody wrote (NaN)
    """

    def __init__(self, blocks: Iterable[str], n: int, param_names: Sequence[str] = (), *,
                 capacity: int | None = None, chunk: int = 4096, fill: float = np.nan):
        self.blocks = tuple(blocks)
        self.n = int(n)
        self.param_names = tuple(param_names)
        self.columns: list[str] = []
        self.slices: dict[str, slice] = {}
        for b in self.blocks:
            cols = block_columns(b, self.n, self.param_names)
            self.slices[b] = slice(len(self.columns), len(self.columns) + len(cols))
            self.columns += cols
        self.index = {c: i for i, c in enumerate(self.columns)}
        self._fill = fill
        self._fixed = capacity is not None
        self._chunk = int(capacity) if self._fixed else int(chunk)
        self._chunks: list[np.ndarray] = []
        self._cur = np.full((self._chunk, len(self.columns)), fill)
        self._n = capacity if self._fixed else 0  # rows in use in _cur
        self._sink = None  # spill_to: where finished rows go
        self._sent = 0     # rows of _cur already given to the sink
        self._spilled = 0  # rows of earlier chunks given to the sink
        self._every = 0

    def spill_to(self, sink, every: int) -> None:
        """From now on give finished rows to ``sink`` (``sink.append(rows)``, rows of shape
        (k, len(columns))) instead of keeping them: at least every ``every`` rows, and a
        whole chunk when it is full, whose memory is then reused.  A row is finished when the
        next one is made; the last one is given by :meth:`flush`.  Only a growing recorder
        with no rows yet can spill; it then has no :meth:`table`."""
        if self._fixed or len(self):
            raise ValueError("only an empty recorder without a fixed capacity can spill")
        self._sink = sink
        self._every = max(1, int(every))

    # ------------------------------------------------------------ rows
    def new_row(self) -> np.ndarray:
        """Append a row (all ``fill``) and return it (a view to write into)."""
        if self._fixed:
            raise ValueError("a recorder of fixed capacity has all its rows already")
        if self._n == self._chunk:
            if self._sink is None:
                self._chunks.append(self._cur)
                self._cur = np.full((self._chunk, len(self.columns)), self._fill)
            else:
                self._sink.append(self._cur[self._sent:])
                self._cur.fill(self._fill)
                self._spilled += self._chunk
                self._sent = 0
            self._n = 0
        elif self._sink is not None and self._n - self._sent >= self._every:
            self._sink.append(self._cur[self._sent:self._n])
            self._sent = self._n
        self._n += 1
        return self._cur[self._n - 1]

    def last_row(self) -> np.ndarray | None:
        """The last row (a view), or None before the first."""
        if self._n:
            return self._cur[self._n - 1]
        return self._chunks[-1][-1] if self._chunks else None

    def row(self, k: int) -> np.ndarray:
        """Row ``k`` of a recorder of fixed capacity (a view)."""
        return self._cur[k]

    def __len__(self) -> int:
        return self._spilled + len(self._chunks) * self._chunk + self._n

    def flush(self) -> None:
        """Give the rows not yet given (the last one included) to the sink, if spilling."""
        if self._sink is not None and self._n > self._sent:
            self._sink.append(self._cur[self._sent:self._n])
            self._sent = self._n

    # ------------------------------------------------------------ filling a row
    def put(self, row: np.ndarray, block: str, value) -> None:
        """Write ``value`` (a scalar, or shape (width,)) into ``block`` of ``row``."""
        row[self.slices[block]] = value

    def put_sample(self, row: np.ndarray, sample) -> None:
        """The blocks of :data:`SAMPLE_BLOCKS` this recorder has, from a Sample (``ps`` only
        when the sample has it)."""
        sl = self.slices
        for b in ("t", "q", "pa", "pb", "qref"):
            if b in sl:
                row[sl[b]] = getattr(sample, b)
        if "ps" in sl and sample.ps is not None:
            row[sl["ps"]] = sample.ps

    def put_estimate(self, row: np.ndarray, est) -> None:
        """The estimator's state (:class:`hydrolog.step.Estimator` attributes) into the
        blocks of :data:`ESTIMATE_BLOCKS` this recorder has."""
        sl = self.slices
        if "m_hat" in sl:
            row[sl["m_hat"]] = est.m_hat
        if "m_lo" in sl:
            lo, hi = est.ci95
            row[sl["m_lo"]] = lo
            row[sl["m_hi"]] = hi
        if "theta" in sl:
            row[sl["theta"]] = est.theta_hat
        if "excitation" in sl:
            row[sl["excitation"]] = est.excitation

    # ------------------------------------------------------------ reading back
    def table(self) -> np.ndarray:
        """Every row, shape (N, len(columns)) (not while spilling: the rows are the sink's)."""
        if self._sink is not None:
            raise ValueError("a spilling recorder keeps no table: the rows are in its sink")
        if self._fixed:
            return self._cur
        return np.vstack(self._chunks + [self._cur[: self._n]])

    def block(self, name: str) -> np.ndarray:
        """The columns of block ``name``: shape (N,) for a one-column block, (N, width) else;
        a view while the recorder has a fixed capacity."""
        a = self.table()[:, self.slices[name]]
        return a[:, 0] if name in SCALAR_BLOCKS else a

    def to_dict(self, blocks: Iterable[str] | None = None) -> dict[str, np.ndarray]:
        """Column name -> (N,) array, for ``blocks`` (default: all)."""
        tab = self.table()
        out = {}
        for b in (self.blocks if blocks is None else blocks):
            sl = self.slices[b]
            for j, c in enumerate(self.columns[sl]):
                out[c] = tab[:, sl.start + j]
        return out

    def frame(self, blocks: Iterable[str] | None = None) -> pd.DataFrame:
        """The columns as a DataFrame (of ``blocks``, default all)."""
        return pd.DataFrame(self.to_dict(blocks))


def trace_log(log: Log, columns: Mapping[str, np.ndarray] | pd.DataFrame, extra: Mapping | None = None) -> Log:
    """``log`` with ``columns`` beside its own (replacing any of the same name) and its
    ``meta.extra`` updated with ``extra`` (``kind``, ``events``, ...)."""
    add = columns if isinstance(columns, pd.DataFrame) else pd.DataFrame(dict(columns))
    fr = log.frame
    base = fr.drop(columns=[c for c in add.columns if c in fr.columns]).reset_index(drop=True)
    frame = pd.concat([base, add.reset_index(drop=True)], axis=1)
    meta_extra = dict(log.meta.extra)
    meta_extra.update(extra or {})
    return Log(frame, log.meta).with_meta(extra=meta_extra)
