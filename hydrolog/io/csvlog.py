"""hydrolog's own CSV: the canonical table as it stands, metadata in ``<name>.meta.json``."""

from __future__ import annotations

import json
import os
import re
from pathlib import Path
from typing import Callable, Iterable, Sequence

import numpy as np
import pandas as pd

from hydrolog.errors import LogReadError
from hydrolog.io.atomic import atomic_file
from hydrolog.io.channelmap import resolve_map
from hydrolog.io.log import Log, LogMeta, canonical_order
from hydrolog.io.matlog import log_from_rows
from hydrolog.io.rosmsg import TopicInfo
from hydrolog.io.scaled import is_float_column


def meta_path(path: Path) -> Path:
    path = Path(path)
    return path.with_name(path.stem + ".meta.json")


def write_csv_log(log: Log, path) -> None:
    frame = log.frame[canonical_order(log.frame.columns)]
    _write(path, lambda tmp: write_csv_table(frame, tmp), log.meta)


def write_csv_blocks(path, columns: Sequence[str], blocks: Iterable[np.ndarray], meta: LogMeta) -> None:
    """hydrolog's CSV of a float64 table given a block of rows at a time (each of shape
    (k, len(columns)), ``columns`` in canonical order), and its ``.meta.json``: the bytes
    :func:`write_csv_log` writes of the whole table, whatever the blocks' sizes (a live
    record is written from its spill this way, docs/live.md)."""
    _write(path, lambda tmp: write_csv_rows(columns, blocks, tmp), meta)


def _write(path, table: Callable[[Path], None], meta: LogMeta) -> None:
    path = Path(path)
    with atomic_file(path) as tmp, atomic_file(meta_path(path)) as tmp_meta:
        table(tmp)
        tmp_meta.write_text(_meta_text(meta))


def _meta_text(meta: LogMeta) -> str:
    d = meta.to_dict()
    d["extra"] = {k: v for k, v in d["extra"].items() if k != "source_topics"}
    return json.dumps(d, indent=2, default=str)


#: the text of a float in hydrolog's CSV: 17 significant digits (every float64 reads back exactly)
FLOAT_FORMAT = "%.17g"
_ROWS = 2048  # rows formatted per write (bounded memory on long logs: about 5 MB of text and floats at 31 columns)


def write_csv_table(frame: pd.DataFrame, path) -> None:
    """``frame.to_csv(path, index=False, float_format=FLOAT_FORMAT)``, byte for byte
    (:func:`write_csv_rows`); a frame with a column that is not float64 (nor a compact float64
    column, hydrolog/io/scaled.py) goes to pandas itself."""
    if not all(is_float_column(dt) for dt in frame.dtypes):
        frame.to_csv(path, index=False, float_format=FLOAT_FORMAT)
        return
    # pieces of rows: a compact column (hydrolog/io/scaled.py) is decoded a piece at a time
    write_csv_rows(list(frame.columns), (frame.iloc[k:k + _ROWS].to_numpy(float)
                                         for k in range(0, len(frame), _ROWS)), path)


def write_csv_rows(columns: Sequence[str], blocks: Iterable[np.ndarray], path) -> None:
    """``frame.to_csv(path, index=False, float_format=FLOAT_FORMAT)`` of the float64 frame
    whose rows are ``blocks`` one after the other (arrays (k, len(columns))), byte for byte,
    formatted a row at a time with one ``%`` per row (about 3x faster than pandas' per-value
    call), at most :data:`_ROWS` rows in memory as text.

    The header is pandas' own; a NaN is written as pandas writes it (an empty field; ``""`` when it is the row's only
    field, as the csv module writes one empty field).
    """
    eol = os.linesep
    row_fmt = ",".join([FLOAT_FORMAT] * len(columns))
    with open(path, "w", newline="") as f:
        f.write(pd.DataFrame(columns=list(columns)).to_csv(index=False, lineterminator=eol))
        for A in blocks:
            for k in range(0, len(A), _ROWS):
                piece = A[k:k + _ROWS]
                nan_rows = np.isnan(piece).any(1)
                lines = [(row_fmt % tuple(r)) if not bad else
                         (",".join("" if v != v else FLOAT_FORMAT % v for v in r) or '""')
                         for r, bad in zip(piece.tolist(), nan_rows.tolist())]
                f.write(eol.join(lines) + eol)


def read_table(path: Path, what: str, **kw) -> tuple[pd.DataFrame, list[str]]:
    """``pandas.read_csv`` with the damage a log file can carry skipped and named, one warning
    each (docs/reading.md): a line with more fields than the header, and a row with a value
    that is not a number (a garbage row); a whole column of text is still an error.

    Returns (frame of float64 columns, warnings)."""
    import warnings as pywarnings

    try:
        with pywarnings.catch_warnings(record=True) as caught:
            pywarnings.simplefilter("always", pd.errors.ParserWarning)
            frame = pd.read_csv(path, on_bad_lines="warn", **kw)
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError, ValueError) as err:
        raise LogReadError(f"{path}: not a readable {what}: {err}") from err
    except OSError as err:
        raise LogReadError(f"{path}: {err}") from err
    warn: list[str] = []
    skipped = []
    for w in caught:
        if issubclass(w.category, pd.errors.ParserWarning):
            skipped += [int(x) for x in re.findall(r"line (\d+)", str(w.message))]
    if skipped:
        warn.append(f"{path}: {len(skipped)} line(s) with more fields than the header skipped: "
                    f"line {_few(skipped)}")
    text = [c for c in frame.columns if not pd.api.types.is_numeric_dtype(frame[c].dtype)]
    if not text:
        return frame, warn

    def name(c):   # a header name, or the 1-based column number of a file without header
        return str(c + 1) if isinstance(c, (int, np.integer)) else str(c)

    conv = {c: pd.to_numeric(frame[c], errors="coerce") for c in text}
    bad = {c: conv[c].isna() & frame[c].notna() for c in text}
    all_text = [c for c in text if bad[c].sum() > len(frame) / 2]
    if all_text:
        raise LogReadError(f"{path}: non-numeric column(s) {', '.join(map(name, all_text))}")
    rows = np.zeros(len(frame), bool)
    for c in text:
        rows |= bad[c].to_numpy()
    k = np.flatnonzero(rows)
    first = next((c for c in text if len(k) and bad[c].iloc[k[0]]), None)
    sample = str(frame[first].iloc[k[0]])[:40] if first is not None else ""
    frame = frame.copy()
    for c in text:
        frame[c] = conv[c]
    if not len(k):          # text only where pandas saw no value (an empty column)
        return frame, warn
    lines = _data_lines(path, len(frame), skipped, kw.get("skiprows") or 0, kw.get("header", 0) is None)
    where = ("line " + _few(lines[i] for i in k)) if lines is not None else \
        ("data row " + _few(i + 1 for i in k))
    warn.append(f"{path}: {len(k)} row(s) with a value that is not a number skipped: {where} "
                f"(first: column {name(first)} = {sample!r})")
    frame = frame[~rows].reset_index(drop=True)
    return frame, warn


def _few(items, n: int = 8) -> str:
    items = [str(i) for i in items]
    return ", ".join(items[:n]) + (f" and {len(items) - n} more" if len(items) > n else "")


def _data_lines(path: Path, n_rows: int, skipped: list[int], skiprows: int, no_header: bool):
    """File line number (1-based) of each data row, or None when they cannot be told."""
    with open(path, "rb") as f:
        raw = f.read().split(b"\n")
    first = skiprows + (0 if no_header else 1)
    gone = set(skipped)
    out = [i + 1 for i in range(first, len(raw)) if raw[i].strip() and (i + 1) not in gone]
    return out if len(out) == n_rows else None


def read_csv_log(path, channel_map=None) -> Log:
    """hydrolog's CSV: header row of canonical names, SI units, sidecar ``<name>.meta.json``.

    The columns go through the same checks as every reader (:mod:`hydrolog.io.align`: repeated
    or out-of-order times, NaN and out-of-range values reported, gaps reported).  With a
    ``channel_map``, columns are taken by the map's ``column`` names (or ``row`` numbers) and
    units instead, which reads any CSV with a header.
    """
    path = Path(path)
    frame, warn = read_table(path, "CSV log")
    if len(frame) == 0:
        raise LogReadError(f"{path}: the log holds no samples")
    cols = [str(c) for c in frame.columns]
    dup = sorted({c for c in cols if cols.count(c) > 1})
    if dup:
        raise LogReadError(f"{path}: repeated column name(s) {', '.join(dup)}")
    topics = [TopicInfo(c, "column", int(frame[c].notna().sum())) for c in cols]
    meta_json = None
    mp = meta_path(path)
    if mp.exists():
        try:
            meta_json = mp.read_text()
            json.loads(meta_json)
        except (json.JSONDecodeError, OSError, UnicodeDecodeError) as err:
            raise LogReadError(f"{mp}: bad metadata sidecar: {err}") from err
    if channel_map is not None:
        cmap = resolve_map(channel_map, "quarc_default")
        log = log_from_rows(frame.to_numpy(float).T, None, cmap, path, "csv", meta_json, topics, [],
                            header=cols, warnings=warn)
    else:
        if "t" not in cols:
            raise LogReadError(f"{path}: no time column 't'")
        order = ["t"] + [c for c in cols if c != "t"]
        cmap = resolve_map(None, "quarc_default")
        log = log_from_rows(frame[order].to_numpy(float).T, order, cmap, path, "csv", meta_json, topics,
                            [], warnings=warn)
    return log.with_meta(channel_map=None if channel_map is None else log.meta.channel_map)


def read_quarc_csv(path, channel_map=None) -> Log:
    """QUARC CSV: time in column 1, one column per signal, optional header row."""
    path = Path(path)
    cmap = resolve_map(channel_map, "quarc_default")
    try:
        with open(path, "rb") as f:
            first = f.readline(1 << 16).decode("utf-8").lstrip("\ufeff").strip()
    except (OSError, UnicodeDecodeError) as err:
        raise LogReadError(f"{path}: not a readable QUARC CSV: {type(err).__name__}: {err}") from err
    cells = [c.strip() for c in first.split(",")]
    try:
        [float(c) for c in cells]
        header = None
    except ValueError:
        header = cells
    frame, warn = read_table(path, "QUARC CSV", header=None, skiprows=1 if header else 0,
                             encoding="utf-8-sig")
    if frame.shape[0] == 0 or frame.shape[1] < 2:
        raise LogReadError(f"{path}: not a QUARC CSV (want time in column 1 and signals after it)")
    topics = [TopicInfo(h if header else f"column {k + 1}", "column", int(frame.shape[0]))
              for k, h in enumerate(header or [None] * frame.shape[1])]
    return log_from_rows(frame.to_numpy(float).T, None, cmap, path, "quarc-csv", None, topics, [],
                         header=header, warnings=warn)
