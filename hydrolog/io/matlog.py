"""QUARC logs: MAT v4/v5 files as the "To Host File" block writes them, and QUARC CSV exports.

A QUARC MAT file holds one matrix with one column per step and time in row 1; the map
(recipes/maps/quarc_default.toml) says which row is which channel and in which unit.
Files written by hydrolog carry two more variables, ``hydrolog_columns`` (the row names,
comma-separated) and ``hydrolog_meta`` (the LogMeta JSON), so that any column (traces)
round-trips bit-exact.  MAT v7.3 files are HDF5, which scipy.io does not read: the error says
to re-save them with ``save -v7`` or export CSV.  A QUARC CSV has time in column 1 and one
column per signal (header row optional); its columns are the MAT rows of the same map
(:func:`hydrolog.io.csvlog.read_quarc_csv` reads it through :func:`log_from_rows`).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from hydrolog.errors import HydrologError, LogReadError
from hydrolog.io.align import Stream, assemble, median_spacing
from hydrolog.io.atomic import atomic_file
from hydrolog.io.channelmap import UNITS, ChannelMap, map_label, resolve_map
from hydrolog.io.log import MissingChannelsError, Log, LogMeta, canonical_order
from hydrolog.io.rosmsg import TRANSIENT_EXTRA, TopicInfo, compact

COLUMNS_VAR = "hydrolog_columns"
META_VAR = "hydrolog_meta"


def _loadmat(path: Path) -> dict:
    import scipy.io

    try:
        with open(path, "rb") as f:
            head = f.read(128)
        if len(head) >= 128 and head[:10] == b"MATLAB 7.3":
            raise NotImplementedError("v7.3")
        return scipy.io.loadmat(str(path), appendmat=False)
    except NotImplementedError as err:
        raise LogReadError(f"{path}: a MAT v7.3 (HDF5) file, which hydrolog cannot read: re-save it "
                           "in MATLAB with save('file.mat', '-v7') or export the data as CSV") from err
    except HydrologError:
        raise
    except Exception as err:  # noqa: BLE001 - scipy raises ValueError, TypeError, OSError, ...
        raise LogReadError(f"{path}: not a readable MAT file: {type(err).__name__}: {err}") from err


def _numeric_vars(data: dict) -> dict[str, np.ndarray]:
    return {k: v for k, v in data.items() if not k.startswith("__") and isinstance(v, np.ndarray)
            and v.ndim == 2 and v.dtype.kind in "fiu" and v.size > 0 and k != COLUMNS_VAR}


def _text(v) -> str | None:
    if v is None:
        return None
    a = np.asarray(v)
    if a.dtype.kind == "U":
        return "".join(a.ravel().tolist()) if a.ndim == 1 or a.shape[0] == 1 else str(a.ravel()[0])
    return None


def mat_topics(path) -> list[TopicInfo]:
    """Variables of a MAT file (name, shape as type, columns as count)."""
    path = Path(path)
    data = _loadmat(path)
    out = []
    for k, v in data.items():
        if k.startswith("__"):
            continue
        a = np.asarray(v)
        t0 = t1 = None
        if a.ndim == 2 and a.dtype.kind in "fiu" and a.shape[1] > 1:
            t0, t1 = float(a[0, 0]), float(a[0, -1])
        out.append(TopicInfo(k, f"{a.dtype} {'x'.join(map(str, a.shape))}",
                             int(a.shape[1]) if a.ndim == 2 else int(a.size), t0, t1))
    return out


def _matrix(data: dict, cmap: ChannelMap, path: Path) -> tuple[str, np.ndarray]:
    num = _numeric_vars(data)
    if cmap.variable and cmap.variable in num:
        return cmap.variable, num[cmap.variable]
    if len(num) == 1:
        return next(iter(num.items()))
    names = ", ".join(f"{k} ({'x'.join(map(str, v.shape))})" for k, v in num.items()) or "none"
    raise LogReadError(f"{path}: cannot tell which variable holds the QUARC matrix (map "
                       f"'{cmap.name}' names '{cmap.variable}'); numeric 2-D variables: {names}")


def log_from_rows(rows: np.ndarray, names: list[str] | None, cmap: ChannelMap, path: Path, fmt: str,
                  meta_json: str | None, topics: list[TopicInfo], issues: list[str],
                  header: list[str] | None = None, warnings: list[str] | None = None) -> Log:
    """Rows (signals x steps) -> Log, via the stored row names or the map."""
    rows = np.asarray(rows, dtype=float)
    n_rows = rows.shape[0]
    streams: dict[str, Stream] = {}
    if names:
        if len(names) != n_rows or names[0] != "t":
            raise LogReadError(f"{path}: {COLUMNS_VAR} names {len(names)} rows but the matrix has "
                               f"{n_rows}")
        t = rows[0]
        for k, name in enumerate(names[1:], 1):
            spec = cmap.spec(name)
            lo, hi = spec.range if spec else (-np.inf, np.inf)
            streams[name] = Stream(name, t, rows[k], lo, hi, where=f"row {k + 1} '{name}'")
        reference = "q1" if "q1" in streams else names[1] if len(names) > 1 else "q1"
    else:
        def row_of(spec):
            if spec.column is not None and header is not None:
                return header.index(spec.column) + 1 if spec.column in header else None
            return spec.row
        trow = (header.index(cmap.time.column) + 1) if (cmap.time.column and header
                                                       and cmap.time.column in header) else cmap.time.row
        if trow > n_rows:
            raise LogReadError(f"{path}: time row {trow} beyond the {n_rows} rows")
        t = rows[trow - 1] * UNITS[cmap.time.unit][1]
        missing = []
        for spec in cmap.channels:
            r = row_of(spec)
            if r is None or r > n_rows:
                missing.append(spec)
                continue
            lo, hi = spec.range
            streams[spec.channel] = Stream(spec.channel, t, spec.to_si(rows[r - 1]), lo, hi,
                                           where=spec.where())
        req = [s for s in missing if s.required]
        if req:
            raise MissingChannelsError(f"{path}: cannot use this log with map '{cmap.name}': missing channels "
                               f"{compact(s.channel for s in req)} ({', '.join(s.where() for s in req)}); "
                               f"the file has {n_rows} rows x {rows.shape[1]} steps"
                               + (f", columns: {', '.join(header)}" if header else ""))
        if missing:
            issues.append(f"map '{cmap.name}': {compact(s.channel for s in missing)} not in the file "
                          f"({n_rows} rows); channels absent")
        reference = cmap.time.reference
    if reference not in streams:
        raise LogReadError(f"{path}: no {reference} channel (the reference clock)")
    finite = np.isfinite(t)
    if not finite.all():
        issues.append(f"time: {int((~finite).sum())} step(s) without a finite time dropped")
        for s in streams.values():
            s.t, s.v = s.t[finite], s.v[finite]
    frame, _ = assemble(streams, reference, cmap.time.max_gap, ns=False, issues=issues,
                        source=str(path), rebase=False)
    meta = LogMeta(source=str(path), format=fmt, channel_map=map_label(cmap))
    if meta_json:
        try:
            stored = LogMeta.from_dict(json.loads(meta_json))
            meta = LogMeta.from_dict({**stored.to_dict(), "source": str(path), "format": fmt,
                                      "channel_map": meta.channel_map})
        except (json.JSONDecodeError, TypeError, AttributeError) as err:
            issues.append(f"stored metadata unreadable ({err}); ignored")
    tt = frame["t"].to_numpy()
    period = meta.sample_period
    if period is None and len(tt) > 1:
        period = median_spacing(tt)
    extra = {**meta.extra, "source_topics": {x.name: x.type for x in topics}}
    meta = LogMeta.from_dict({**meta.to_dict(), "sample_period": period, "extra": extra,
                              "issues": list(meta.issues) + [i for i in issues if i not in meta.issues],
                              "warnings": list(meta.warnings) + list(warnings or [])})
    return Log(frame, meta).validate()


def read_mat_log(path, channel_map=None) -> Log:
    """Read a QUARC MAT v4/v5 file (map: quarc_default unless given)."""
    path = Path(path)
    cmap = resolve_map(channel_map, "quarc_default")
    data = _loadmat(path)
    issues: list[str] = []
    topics = [TopicInfo(k, f"{np.asarray(v).dtype} {'x'.join(map(str, np.shape(v)))}",
                        int(np.shape(v)[1]) if np.ndim(v) == 2 else int(np.size(v)))
              for k, v in data.items() if not k.startswith("__")]
    var, mat = _matrix(data, cmap, path)
    names_txt = _text(data.get(COLUMNS_VAR)) if channel_map is None else None
    names = names_txt.split(",") if names_txt else None
    if names is None and mat.shape[0] > mat.shape[1] and mat.shape[1] >= 2 \
            and np.all(np.diff(mat[:, 0]) > 0):
        issues.append(f"{var}: {mat.shape[0]} x {mat.shape[1]} with time down column 1: read as one "
                      "row per step (transposed from the QUARC layout)")
        mat = mat.T
    return log_from_rows(mat, names, cmap, path, "mat", _text(data.get(META_VAR)), topics, issues)


def write_mat_log(log: Log, path, channel_map=None) -> None:
    """QUARC layout (v5): ``data`` = [t; channels...] one column per step, plus the row names
    and the LogMeta so that hydrolog reads it back exactly."""
    import scipy.io

    path = Path(path)
    cols = canonical_order(log.frame.columns)
    rows = log.frame[cols].to_numpy(float).T
    d = log.meta.to_dict()
    d["extra"] = {k: v for k, v in d["extra"].items() if k not in TRANSIENT_EXTRA}
    with atomic_file(path) as tmp, open(tmp, "wb") as f:
        scipy.io.savemat(f, {"data": rows, COLUMNS_VAR: ",".join(cols),
                             META_VAR: json.dumps(d, default=str)}, format="5", do_compression=True)
