"""CAN logs (candump .log, .asc, .blf, .trc, python-can .csv) decoded with cantools from a DBC.

``can.LogReader`` streams the frames; each frame the map needs is decoded with cantools and
its signals are appended to a chunked float64 accumulator per DBC message (no Python object
per frame survives), so memory grows with the decoded table, not with the file.  The map
(recipes/maps/can_default.toml, DBC recipes/dbc/lab4dof.dbc) names a signal per channel; a
signal's choice value ``NaN`` (the most negative raw value in lab4dof.dbc) is a dropout.
Frames put on the joint-angle frame's clock by :mod:`hydrolog.io.align`.  Writing uses
cantools to encode and ``can.Logger`` to write (the suffix picks the format); the LogMeta goes
in ``<name>.<suffix>.meta.json`` beside it.
"""

from __future__ import annotations

import json
import tempfile
from pathlib import Path

import numpy as np

from hydrolog.errors import ConfigError, HydrologError, LogReadError, LogWriteError
from hydrolog.io.align import SpilledStream, assemble, median_spacing
from hydrolog.io.canmap import map_dbc, routes_from_map
from hydrolog.io.channelmap import ChannelMap, map_label, resolve_map
from hydrolog.io.log import MissingChannelsError, Log, LogMeta
from hydrolog.io.rosmsg import TRANSIENT_EXTRA, TopicInfo, compact
from hydrolog.io.atomic import atomic_file

CHUNK_ROWS = 65536


class _Chunked:
    """Append-only float64 table of rows of ``width``, read back one column at a time.

    Rows gather in one fixed-size chunk held column by column, shape (width, CHUNK_ROWS); a full
    chunk is appended to the spill file ``spill`` (a binary file object) when given, else kept
    in a list.  :meth:`finish` moves the last, partial chunk to the spill file too, so that the
    file holds every sample and memory none.  :meth:`column` returns one column, shape (n,),
    read straight into its own array (rows [lo, hi) of it: a signal comes back a block at a time).
    """

    def __init__(self, width: int, spill=None):
        self.width = width
        self.spill = spill
        self.chunks: list[np.ndarray] = []
        self.spilled = 0                       # rows in the spill file's full chunks
        self.tail = 0                          # rows of the partial chunk after them (finish)
        self.cur = np.empty((width, CHUNK_ROWS))
        self.n = 0

    def __len__(self) -> int:
        return self.spilled + len(self.chunks) * CHUNK_ROWS + self.tail + self.n

    def _full(self) -> None:
        if self.spill is not None:
            self.cur.tofile(self.spill)
            self.spilled += CHUNK_ROWS
        else:
            self.chunks.append(self.cur)
            self.cur = np.empty((self.width, CHUNK_ROWS))
        self.n = 0

    def append(self, row) -> None:
        if self.n == CHUNK_ROWS:
            self._full()
        self.cur[:, self.n] = row
        self.n += 1

    def extend(self, rows: np.ndarray) -> None:
        """Append rows (m, width) at once."""
        k = 0
        while k < len(rows):
            if self.n == CHUNK_ROWS:
                self._full()
            m = min(CHUNK_ROWS - self.n, len(rows) - k)
            self.cur[:, self.n:self.n + m] = rows[k:k + m].T
            self.n += m
            k += m

    def finish(self) -> None:
        """No more rows: the partial chunk goes to the spill file (when there is one)."""
        if self.spill is not None and self.n and not self.tail:
            np.ascontiguousarray(self.cur[:, :self.n]).tofile(self.spill)
            self.spill.flush()
            self.tail, self.n = self.n, 0
            self.cur = np.empty((self.width, 0))

    def reset(self) -> None:
        """Forget every row (the spill file is emptied)."""
        if self.spill is not None:
            self.spill.seek(0)
            self.spill.truncate()
        self.chunks, self.spilled, self.tail, self.n = [], 0, 0, 0
        self.cur = np.empty((self.width, CHUNK_ROWS))

    def _read(self, offset: int, out: np.ndarray) -> None:
        self.spill.seek(offset * 8)
        got = self.spill.readinto(memoryview(out).cast("B"))
        if got != out.nbytes:
            raise OSError(f"spill file gave {got} of {out.nbytes} bytes")

    def column(self, j: int, lo: int = 0, hi: int | None = None) -> np.ndarray:
        """Column ``j`` of rows [lo, hi) (default: every row), shape (hi - lo,)."""
        n = len(self)
        hi = n if hi is None else min(hi, n)
        out = np.empty(max(hi - lo, 0))
        if self.spill is not None:
            self.spill.flush()
        w, start = self.width, 0
        # the pieces in row order: (rows, where column j of them is)
        pieces = [(CHUNK_ROWS, ("file", (c * w + j) * CHUNK_ROWS)) for c in range(self.spilled // CHUNK_ROWS)]
        pieces += [(CHUNK_ROWS, ("mem", chunk[j])) for chunk in self.chunks]
        if self.tail:
            pieces.append((self.tail, ("file", self.spilled * w + j * self.tail)))
        pieces.append((self.n, ("mem", self.cur[j, :self.n])))
        for rows, (kind, src) in pieces:
            a, b = max(lo, start), min(hi, start + rows)
            if a < b:
                dst = out[a - lo:b - lo]
                if kind == "file":
                    self._read(src + a - start, dst)
                else:
                    dst[:] = src[a - start:b - start]
            start += rows
        return out

    def array(self) -> np.ndarray:
        """All rows, shape (n, width)."""
        out = np.empty((len(self), self.width))
        for j in range(self.width):
            out[:, j] = self.column(j)
        return out


def load_dbc(cmap: ChannelMap, dbc=None):
    """The cantools database of the map (or ``dbc``) and its path (:func:`hydrolog.io.canmap.map_dbc`)."""
    return map_dbc(cmap, dbc)


def signal_plan(db, cmap: ChannelMap, dbc_path):
    """frame id -> (cantools message, [channel spec]) of every CAN entry of the map, resolved by
    the one CAN resolver (:func:`hydrolog.io.canmap.routes_from_map`: strict, the rules live
    mode uses)."""
    plan: dict[int, tuple] = {}
    for r in routes_from_map(cmap, db, dbc_path):
        plan.setdefault(r.frame_id, (db.get_message_by_frame_id(r.frame_id), []))[1].append(cmap.spec(r.channel))
    return plan, []


def _reader(path: Path):
    import can

    return can.LogReader(str(path))


def meta_path(path: Path) -> Path:
    """``bus.log`` -> ``bus.log.meta.json``: the full name, so that a CAN log and a CSV of the
    same stem in one folder keep their own metadata."""
    path = Path(path)
    return path.with_name(path.name + ".meta.json")


def _check_complete(reader, path: Path) -> None:
    """Formats whose header states the file's size (BLF) tell a truncated file apart."""
    want = getattr(reader, "file_size", None)
    if isinstance(want, int) and want > 0 and path.stat().st_size < want:
        raise LogReadError(f"{path}: truncated: the header says {want} bytes, the file has "
                           f"{path.stat().st_size}")


def _wrap(path: Path, err: Exception) -> LogReadError:
    return LogReadError(f"{path}: not a readable CAN log: {type(err).__name__}: {err}")


def can_topics(path, channel_map=None) -> list[TopicInfo]:
    """Frames of a CAN log: one entry per arbitration id, named from the DBC when it knows it."""
    path = Path(path)
    cmap = resolve_map(channel_map, "can_default")
    try:
        db, _ = load_dbc(cmap)
        names = {m.frame_id: m.name for m in db.messages}
    except ConfigError:
        names = {}
    counts: dict[int, int] = {}
    first: dict[int, float] = {}
    last: dict[int, float] = {}
    try:
        reader = _reader(path)
        for msg in reader:
            i = msg.arbitration_id
            counts[i] = counts.get(i, 0) + 1
            first.setdefault(i, msg.timestamp)
            last[i] = msg.timestamp
        _check_complete(reader, path)
    except HydrologError:
        raise
    except Exception as err:  # noqa: BLE001
        raise _wrap(path, err) from err
    if not counts:
        raise LogReadError(f"{path}: no CAN frames in the file")
    return [TopicInfo(f"0x{i:X}", names.get(i, "unknown frame"), counts[i], first[i], last[i])
            for i in sorted(counts)]


def read_can_log(path, channel_map=None, *, compact_columns: bool = True) -> Log:
    """Read a CAN log into the canonical Log (map: can_default with recipes/dbc/lab4dof.dbc).

    ``compact_columns``: each linear integer DBC signal's column is kept as its raw integers
    (:mod:`hydrolog.io.scaled`) wherever that gives back its float64 values bit for bit; False
    gives every column as float64 (the same values)."""
    path = Path(path)
    cmap = resolve_map(channel_map, "can_default")
    db, dbc_path = load_dbc(cmap)
    plan, missing_specs = signal_plan(db, cmap, dbc_path)
    try:
        with tempfile.TemporaryDirectory(prefix="hydrolog_can_") as spill_dir:
            spills = {fid: open(Path(spill_dir) / f"{fid:x}.f64", "w+b") for fid in plan}
            try:
                return _read_can(path, cmap, plan, missing_specs, spills, compact_columns)
            finally:
                for f in spills.values():
                    f.close()
    except OSError as err:   # the spill files (temporary folder full, ...)
        raise LogReadError(f"{path}: while buffering decoded frames: {err}") from err


def _decode_row(decode, sigs, timestamp, data):
    """One frame's row [t, signal values...] through cantools, or None when it cannot decode."""
    nan = float("nan")
    try:
        vals = decode(data, decode_choices=True)
    except Exception:  # noqa: BLE001 - a short or malformed frame: counted, reported
        return None
    row = [timestamp]
    for s in sigs:
        v = vals.get(s, nan)
        row.append(v if isinstance(v, (int, float)) else nan)   # choice "NaN": dropout
    return row


def _read_frames(path: Path, acc, decoders):
    """python-can's LogReader over the file: (frames, unmapped id -> count, undecodable)."""
    counts: dict[int, int] = {}
    bad_decode = 0
    n_frames = 0
    try:
        reader = _reader(path)
        for msg in reader:
            n_frames += 1
            fid = msg.arbitration_id
            d = decoders.get(fid)
            if d is None:
                counts[fid] = counts.get(fid, 0) + 1
                continue
            if msg.is_error_frame or msg.is_remote_frame:
                continue
            row = _decode_row(d[0], d[1], msg.timestamp, msg.data)
            if row is None:
                bad_decode += 1
                continue
            acc[fid].append(row)
        _check_complete(reader, path)
    except HydrologError:
        raise
    except Exception as err:  # noqa: BLE001
        raise _wrap(path, err) from err
    return n_frames, counts, bad_decode


def _read_candump_bulk(path: Path, plan, acc, decoders):
    """The bulk candump path (:mod:`hydrolog.io.candump`): the same figures as
    :func:`_read_frames`, or (None, {}, 0) when the file holds what only python-can reads."""
    from hydrolog.io import candump

    bulk = {fid: candump.bulk_decoder(m, [s.signal for s in specs]) for fid, (m, specs) in plan.items()}
    counts: dict[int, int] = {}
    bad_decode = n_frames = 0
    with open(path, "rb") as f:
        try:
            for block in candump.blocks(f):
                times, ids, dlen, data = candump.parse_block(block)
                n_frames += len(ids)
                u, inv = np.unique(ids, return_inverse=True)
                for k, fid in enumerate(u.tolist()):
                    rows = np.flatnonzero(inv == k)
                    if fid not in decoders:
                        counts[fid] = counts.get(fid, 0) + len(rows)
                        continue
                    m = plan[fid][0]
                    dec = bulk[fid]
                    if dec is not None and (dlen[rows] == m.length).all():
                        vals = dec(data[rows, :m.length])
                        check = [_decode_row(*decoders[fid], times[r], bytes(data[r, :m.length]))
                                 for r in rows[:4]]
                        if all(c is not None for c in check) and \
                                np.array_equal(np.array(check)[:, 1:], vals[:len(check)], equal_nan=True):
                            acc[fid].extend(np.column_stack([times[rows], vals]))
                            continue
                        bulk[fid] = None    # never expected: cantools decides from here on
                    for r in rows:
                        row = _decode_row(*decoders[fid], times[r], bytes(data[r, :dlen[r]]))
                        if row is None:
                            bad_decode += 1
                        else:
                            acc[fid].append(row)
        except candump.NotBulk:
            return None, {}, 0
    return n_frames, counts, bad_decode


def compact_steps(present) -> dict:
    """channel -> the steps from its DBC signal's raw integers to its SI values
    (:func:`hydrolog.io.candump.steps`), for every linear integer signal of ``present``
    (frame id -> (cantools message, [channel spec]))."""
    from hydrolog.io.candump import steps

    out = {}
    for m, specs in present.values():
        for spec in specs:
            st = steps(m.get_signal_by_name(spec.signal), spec)
            if st is not None:
                out[spec.channel] = st
    return out


def _read_can(path: Path, cmap: ChannelMap, plan, missing_specs, spills, compact_columns: bool) -> Log:
    """The streaming pass and the assembly of :func:`read_can_log`; decoded samples go to one
    spill file per DBC message and are placed one signal at a time, a block of its samples at a
    time (:class:`hydrolog.io.align.SpilledStream`), so memory holds the table plus one block."""
    acc = {fid: _Chunked(1 + len(specs), spills[fid]) for fid, (_, specs) in plan.items()}
    decoders = {fid: (m.decode, [s.signal for s in specs]) for fid, (m, specs) in plan.items()}
    n_frames, counts, bad_decode = None, {}, 0
    if path.suffix.lower() == ".log":
        try:
            n_frames, counts, bad_decode = _read_candump_bulk(path, plan, acc, decoders)
        except OSError as err:
            raise _wrap(path, err) from err
    if n_frames is None:                  # python-can's reader (every format, any candump)
        for a in acc.values():
            a.reset()
        n_frames, counts, bad_decode = _read_frames(path, acc, decoders)
    if n_frames == 0:
        raise LogReadError(f"{path}: no CAN frames in the file")
    issues: list[str] = []
    present = {}
    for fid, (m, specs) in plan.items():
        if len(acc[fid]) == 0:
            missing_specs.extend(specs)
        else:
            present[fid] = (m, specs)

    for a in acc.values():
        a.finish()                        # every sample in the spill files, none in memory

    def loader(fid, k):
        m, specs = present[fid]
        spec = specs[k - 1]

        def read(lo_row: int, hi_row: int):
            a = acc[fid]
            return a.column(0, lo_row, hi_row), spec.to_si(a.column(k, lo_row, hi_row), inplace=True)

        def load() -> dict[str, SpilledStream]:
            lo, hi = spec.range
            return {spec.channel: SpilledStream(spec.channel, len(acc[fid]), read, lo, hi,
                                                where=spec.where() if spec.message else
                                                f"CAN {m.name}.{spec.signal}")}
        return load

    have = {s.channel for _, specs in present.values() for s in specs}
    frames_seen = ", ".join(f"0x{i:X} ({n})" for i, n in sorted(counts.items())[:12])
    req = [s for s in missing_specs if s.required]
    if req or cmap.time.reference not in have:
        raise MissingChannelsError(f"{path}: cannot use this log with map '{cmap.name}': no frames "
                                   f"carrying {compact(s.channel for s in req) or cmap.time.reference} "
                                   f"({', '.join(s.signal for s in req)}); the file has {n_frames} frames"
                                   + (f", ids not in the DBC: {frames_seen}" if counts else ""))
    if missing_specs:
        issues.append(f"map '{cmap.name}': {compact(s.channel for s in missing_specs)} not in the "
                      "DBC or the log; channels absent")
    if counts:
        issues.append(f"{sum(counts.values())} frame(s) with ids not mapped: {frames_seen}; ignored")
    if bad_decode:
        issues.append(f"{bad_decode} frame(s) that the DBC could not decode (wrong length); dropped")
    lazy = [([spec.channel], loader(fid, k)) for fid, (_, specs) in present.items()
            for k, spec in enumerate(specs, 1)]
    frame, t0 = assemble({}, cmap.time.reference, cmap.time.max_gap, ns=False, issues=issues,
                         source=str(path), lazy=lazy, compact=compact_steps(present) if compact_columns else None)
    meta = LogMeta(start_time=t0, source=str(path), format="can", channel_map=map_label(cmap))
    mp = meta_path(path)
    if mp.is_file():
        try:
            stored = LogMeta.from_dict(json.loads(mp.read_text()))
            meta = LogMeta.from_dict({**stored.to_dict(), "source": str(path), "format": "can",
                                      "channel_map": meta.channel_map,
                                      "start_time": stored.start_time if stored.start_time is not None
                                      else t0})
        except (json.JSONDecodeError, TypeError, AttributeError, OSError) as err:
            issues.append(f"{mp}: unreadable metadata sidecar ({err}); ignored")
    t = frame["t"].to_numpy()
    period = meta.sample_period if meta.sample_period else (
        median_spacing(t) if len(t) > 1 else None)
    extra = {**meta.extra, "source_topics": {f"0x{fid:X}": m.name for fid, (m, _) in plan.items()}}
    meta = LogMeta.from_dict({**meta.to_dict(), "sample_period": period, "extra": extra,
                              "issues": list(meta.issues) + [i for i in issues if i not in meta.issues]})
    return Log(frame, meta).validate()


def write_can_log(log: Log, path, channel_map=None) -> None:
    """Encode every row's frames with the DBC and write them with ``can.Logger`` (suffix: .log
    candump, .asc, .blf, .trc).  NaN values are sent as the signal's ``NaN`` choice.  Columns
    without a DBC signal (traces) are not carried: CAN holds what the rig sends."""
    import can

    path = Path(path)
    cmap = resolve_map(channel_map, "can_default")
    db, dbc_path = load_dbc(cmap)
    plan, _ = signal_plan(db, cmap, dbc_path)
    cols = set(log.frame.columns)
    frames = []
    for fid, (m, specs) in sorted(plan.items()):
        present = [s for s in specs if s.channel in cols]
        if not present:
            continue
        sig_names = [s.name for s in m.signals]
        vals = {s.signal: s.from_si(log.frame[s.channel].to_numpy(float)) for s in present}
        frames.append((m, sig_names, vals))
    start = log.meta.start_time or 0.0
    t = log.t
    with atomic_file(path) as tmp, atomic_file(meta_path(path)) as tmp_meta:
        writer = can.Logger(str(tmp))
        try:
            for k in range(len(t)):
                ts = start + float(t[k])
                for m, sig_names, vals in frames:
                    data = {}
                    for s in sig_names:
                        v = vals[s][k] if s in vals else float("nan")
                        data[s] = "NaN" if not np.isfinite(v) else float(v)
                    try:
                        payload = m.encode(data, strict=True)
                    except Exception as err:  # noqa: BLE001 - out of the DBC's range
                        raise LogWriteError(f"{path}: row {k} (t = {t[k]:g} s): {m.name} cannot "
                                            f"encode {data}: {err}") from err
                    writer.on_message_received(can.Message(timestamp=ts, arbitration_id=m.frame_id,
                                                           is_extended_id=False, data=payload,
                                                           channel="can0"))
        finally:
            writer.stop()
        d = log.meta.to_dict()
        d["extra"] = {k: v for k, v in d["extra"].items() if k not in TRANSIENT_EXTRA}
        d["start_time"] = start
        tmp_meta.write_text(json.dumps(d, indent=2, default=str))
