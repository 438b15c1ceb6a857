"""Serialized ROS messages -> numpy columns as they stream (the one read path of ROS logs).

The containers (rosbags for ROS 1 and ROS 2 bags, the mcap library for bare MCAP) hand over
``(stamp ns, raw bytes)`` per message of the topics the map needs; a :class:`TopicSink` per
topic turns them into an int64 stamp column and one float64 column per map entry (plus the
``/hydrolog/extra`` array), in batches, keeping no message object.  Two ways through a batch,
documented in docs/reading.md:

- **bulk** (fixed layout): messages of one byte length whose *skeleton* (every byte that is
  not a number: CDR header, string and sequence lengths, strings, padding) equals that of a
  template message are cut into columns with numpy at the byte offsets of the template.  The
  offsets come from rosbags itself: each numeric field of the template is changed in turn,
  the message re-serialized with rosbags, and the bytes that changed are that field's (the
  template must re-serialize to its own bytes).  Equal skeletons mean equal parse paths, so
  the numbers read are those rosbags' deserializer gives (a test checks it on every topic of
  every fixture);
- **per message**: everything else (another length, another skeleton, no layout) goes
  through rosbags' deserializer (or the caller's decoder, e.g. JSON) and the map's field rules.
"""

from __future__ import annotations

import dataclasses
from array import array
from typing import Any, Callable

import numpy as np

BATCH = 8192          # messages per topic decoded together
MAX_LAYOUTS = 8       # distinct byte lengths per topic given a bulk layout

_DTYPES = {"bool": "?", "byte": "u1", "char": "u1", "octet": "u1", "int8": "i1", "uint8": "u1",
           "int16": "i2", "uint16": "u2", "int32": "i4", "uint32": "u4", "int64": "i8",
           "uint64": "u8", "float32": "f4", "float64": "f8"}


# ------------------------------------------------------------------ field rules (per message)
def get_field(msg, path: str):
    """``msg.a.b`` for objects (rosbags, mcap_ros2) and dicts (JSON)."""
    cur = msg
    for part in path.split("."):
        cur = cur[part] if isinstance(cur, dict) else getattr(cur, part)
    return cur


def header_stamp_ns(msg) -> int | None:
    """The header stamp in ns, or None for a message without a header."""
    try:
        st = get_field(msg, "header.stamp")
    except (AttributeError, KeyError, TypeError):
        return None
    try:
        sec = get_field(st, "sec")
        nsec = get_field(st, "nanosec") if not (isinstance(st, dict) and "nsec" in st) else st["nsec"]
    except (AttributeError, KeyError, TypeError):
        return None
    return int(sec) * 1_000_000_000 + int(nsec)


def field_value(msg, field: str | None, select) -> float:
    """One map entry's value in a decoded message (NaN when the message lacks it)."""
    try:
        f = get_field(msg, field or "data")
        if select is None:
            return float(f)
        if isinstance(select, int):
            return float(f[select]) if len(f) > select else np.nan
        names = list(get_field(msg, "name"))
        return float(f[names.index(select)]) if select in names and \
            names.index(select) < len(f) else np.nan
    except (AttributeError, KeyError, TypeError, ValueError, IndexError):
        return np.nan


def extra_labels(msg) -> list[str]:
    """Column names carried by a /hydrolog/extra Float64MultiArray (layout.dim[0].label)."""
    try:
        dims = get_field(msg, "layout.dim")
        label = get_field(dims[0], "label") if len(dims) else ""
    except (AttributeError, KeyError, TypeError, IndexError):
        return []
    return [x for x in str(label).split(",") if x]


# ------------------------------------------------------------------ bulk layouts
@dataclasses.dataclass(frozen=True)
class Layout:
    """Where the numbers of one fixed-layout message sit.

    length : int, bytes of the serialized message
    skel_idx, skel_val : positions (K,) and values (K,) uint8 of every non-number byte
    fields : leaf path (tuple) -> (offset, numpy dtype, element count)
    template : the decoded template message (strings and names are the batch's too)
    """

    length: int
    skel_idx: np.ndarray
    skel_val: np.ndarray
    fields: dict
    template: Any


def _leaves(msg, msgtype: str, typestore, path=()):
    """(path, dtype str, value, is_array) of every numeric field of ``msg``, depth first."""
    from rosbags.interfaces import Nodetype

    _, fields = typestore.fielddefs[msgtype]
    for name, (node, detail) in fields:
        v = getattr(msg, name)
        p = path + (name,)
        if node == Nodetype.BASE:
            if detail[0] in _DTYPES:
                yield p, _DTYPES[detail[0]], v, False
        elif node == Nodetype.NAME:
            yield from _leaves(v, detail, typestore, p)
        else:   # ARRAY / SEQUENCE
            (sub_node, sub_detail), _ = detail
            if sub_node == Nodetype.BASE:
                if sub_detail[0] in _DTYPES:
                    yield p, _DTYPES[sub_detail[0]], v, True
            elif sub_node == Nodetype.NAME:
                for k, e in enumerate(v):
                    yield from _leaves(e, sub_detail, typestore, p + (k,))


def _replace(msg, path, value):
    head = path[0]
    if isinstance(head, int):
        out = list(msg)
        out[head] = value if len(path) == 1 else _replace(msg[head], path[1:], value)
        return out
    new = value if len(path) == 1 else _replace(getattr(msg, head), path[1:], value)
    return dataclasses.replace(msg, **{head: new})


def _flipped(v, dt: str, is_array: bool):
    """``v`` with every bit changed (bool: negated), same type and length."""
    if dt == "?":
        return np.logical_not(v) if is_array else (not v)
    a = np.asarray(v, dtype=dt)
    out = (np.ascontiguousarray(a).view(np.uint8) ^ 0xFF).view(dt).reshape(a.shape)
    return out if is_array else out.item()


def find_layout(raw, msgtype: str, typestore, ros1: bool) -> Layout | None:
    """The bulk layout of ``raw`` (one serialized message), or None when rosbags does not give
    back its own bytes or a field's bytes cannot be told apart."""
    ser = typestore.serialize_ros1 if ros1 else typestore.serialize_cdr
    de = typestore.deserialize_ros1 if ros1 else typestore.deserialize_cdr
    raw = bytes(raw)
    try:
        msg = de(raw, msgtype)
        if bytes(ser(msg, msgtype)) != raw:
            return None
        base = np.frombuffer(raw, np.uint8)
        is_value = np.zeros(len(raw), bool)
        fields = {}
        for path, dt, v, is_array in _leaves(msg, msgtype, typestore):
            n = len(v) if is_array else 1
            width = np.dtype(dt).itemsize * n
            if n == 0:
                fields[path] = (0, np.dtype(dt), 0)
                continue
            b = np.frombuffer(bytes(ser(_replace(msg, path, _flipped(v, dt, is_array)), msgtype)), np.uint8)
            if len(b) != len(raw):
                return None
            diff = np.flatnonzero(b != base)
            if len(diff) == 0 or diff[-1] - diff[0] + 1 != width or (dt != "?" and len(diff) != width):
                return None
            off = int(diff[0])
            for order in "<>":
                dtype = np.dtype(order + dt) if dt not in ("?", "u1", "i1") else np.dtype(dt)
                got = np.frombuffer(raw, dtype, n, off)
                if np.array_equal(got, np.asarray(v, dtype=dtype).reshape(n), equal_nan=dtype.kind == "f"):
                    break
            else:
                return None
            is_value[off:off + width] = True
            fields[path] = (off, dtype, n)
    except Exception:  # noqa: BLE001 - a message rosbags cannot handle has no bulk layout
        return None
    idx = np.flatnonzero(~is_value)
    return Layout(len(raw), idx, base[idx].copy(), fields, msg)


def _path_of(field: str | None) -> tuple:
    return tuple((field or "data").split("."))


# ------------------------------------------------------------------ one topic's columns
class _RowBytes:
    """The rows of a (N, L) uint8 block as bytes, on demand (the per-message path)."""

    def __init__(self, block: np.ndarray):
        self.block = block

    def __len__(self) -> int:
        return len(self.block)

    def __getitem__(self, k) -> bytes:
        return self.block[k].tobytes()


class _Columns:
    """Growing float64 columns plus an int64 stamp column (array.array: 8 bytes a value)."""

    def __init__(self, width: int):
        self.stamps = array("q")
        self.cols = [array("d") for _ in range(width)]

    def extend(self, stamps: np.ndarray, values: np.ndarray) -> None:
        self.stamps.frombytes(np.ascontiguousarray(stamps, np.int64).tobytes())
        for k, c in enumerate(self.cols):
            c.frombytes(np.ascontiguousarray(values[:, k], np.float64).tobytes())

    def arrays(self) -> tuple[np.ndarray, np.ndarray]:
        st = np.frombuffer(self.stamps, np.int64).copy() if len(self.stamps) else np.empty(0, np.int64)
        vals = np.empty((len(st), len(self.cols)))
        for k, c in enumerate(self.cols):
            if len(c):
                vals[:, k] = np.frombuffer(c, np.float64)
        self.stamps, self.cols = array("q"), [array("d") for _ in self.cols]
        return st, vals


class TopicSink:
    """One topic's messages -> stamps (ns) and one column per wanted (field, select).

    Parameters
    ----------
    topic, msgtype : str
    wanted : list of (field, select), the map's entries on this topic
    use_header : stamp from the message header (else the container's record time)
    decode : raw bytes -> decoded message (rosbags, JSON...), for the per-message path
    typestore, ros1 : rosbags typestore and serialization of the bulk path (None: no bulk)
    extra : also keep the whole ``data`` array and the column labels (``/hydrolog/extra``)
    """

    def __init__(self, topic: str, msgtype: str, wanted: list, *, use_header: bool,
                 decode: Callable[[bytes], Any], typestore=None, ros1: bool = False,
                 extra: bool = False):
        self.topic, self.msgtype, self.wanted = topic, msgtype, list(wanted)
        self.use_header, self.decode = use_header, decode
        self.typestore, self.ros1, self.extra = typestore, ros1, extra
        self.cols = _Columns(len(self.wanted))
        self.labels: list[str] | None = None
        self.extra_rows: list[np.ndarray] = []
        self._raw: list = []
        self._rec: list[int] = []
        self._layouts: dict[int, Layout | None] = {}
        self.n_bulk = 0
        self.n_single = 0
        self.count = 0

    def add(self, stamp: int, raw) -> None:
        """One message: its record time (ns) and serialized bytes."""
        self._rec.append(stamp)
        self._raw.append(raw)
        if len(self._raw) >= BATCH:
            self.flush()

    def add_block(self, stamps: np.ndarray, block: np.ndarray) -> None:
        """Messages of one byte length at once: stamps (N,) int64 ns, block (N, L) uint8."""
        self.flush()
        self._process(np.asarray(stamps, np.int64), None, block)

    # ---------------------------------------------------------------- batches
    def flush(self) -> None:
        if self._raw:
            raws, rec = self._raw, np.asarray(self._rec, np.int64)
            self._raw, self._rec = [], []
            self._process(rec, raws, None)

    def _process(self, rec: np.ndarray, raws: list | None, block: np.ndarray | None) -> None:
        """Decode one batch (a list of raw messages, or one same-length block) into columns."""
        n = len(rec)
        self.count += n
        if raws is None:
            raws = _RowBytes(block)
        stamps = rec.copy()
        values = np.full((n, len(self.wanted)), np.nan)
        keep = np.ones(n, bool)
        if self.extra and self.labels is None:
            first = self.decode(raws[0])
            self.labels = extra_labels(first) if first is not None else []
        xrows = np.full((n, len(self.labels)), np.nan) if self.extra else None
        done = np.zeros(n, bool)
        if self.typestore is not None:
            if block is not None:
                groups = [(block.shape[1], np.arange(n))]
            else:
                lengths = np.fromiter(map(len, raws), np.int64, n)
                groups = [(int(L), np.flatnonzero(lengths == L)) for L in np.unique(lengths)]
            for length, rows in groups:
                lay = self._layout(length, raws[rows[0]])
                if lay is not None:
                    buf = block if block is not None else \
                        np.frombuffer(b"".join([raws[k] for k in rows]), np.uint8).reshape(len(rows), length)
                    done[self._bulk(lay, rows, buf, stamps, values, xrows)] = True
        single = np.flatnonzero(~done)
        for k in single:
            msg = self.decode(raws[k])
            if msg is None:
                keep[k] = False
                continue
            if self.use_header:
                h = header_stamp_ns(msg)
                if h is not None:
                    stamps[k] = h
            for j, (fld, sel) in enumerate(self.wanted):
                values[k, j] = field_value(msg, fld, sel)
            if xrows is not None:
                try:
                    row = np.asarray(get_field(msg, "data"), dtype=float).ravel()
                except (AttributeError, KeyError, TypeError, ValueError):
                    continue
                m = min(len(row), xrows.shape[1])
                xrows[k, :m] = row[:m]
        self.n_single += len(single)
        self.n_bulk += n - len(single)
        if not keep.all():
            stamps, values = stamps[keep], values[keep]
            xrows = xrows[keep] if xrows is not None else None
        self.cols.extend(stamps, values)
        if xrows is not None:
            self.extra_rows.append(xrows)

    def _layout(self, length: int, raw) -> Layout | None:
        if length not in self._layouts:
            lay = None
            if len(self._layouts) < MAX_LAYOUTS:
                lay = find_layout(raw, self.msgtype, self.typestore, self.ros1)
                if lay is not None and not self._usable(lay):
                    lay = None
            self._layouts[length] = lay
        return self._layouts[length]

    def _usable(self, lay: Layout) -> bool:
        """Every wanted field is a numeric leaf of the layout (else the per-message rules)."""
        for fld, sel in self.wanted:
            if _path_of(fld) not in lay.fields:
                return False
        if self.use_header and ("header", "stamp", "sec") in lay.fields and \
                ("header", "stamp", "nanosec") not in lay.fields:
            return False
        if self.extra and ("data",) not in lay.fields:
            return False
        return True

    def _bulk(self, lay: Layout, rows: np.ndarray, buf: np.ndarray, stamps, values, xrows) -> np.ndarray:
        """Cut ``buf`` (the batch's ``rows``, one byte length) into columns; returns the rows
        done (those whose skeleton equals the layout's)."""
        same = (buf[:, lay.skel_idx] == lay.skel_val).all(axis=1)
        if not same.all():
            buf, rows = buf[same], rows[same]
        if len(rows) == 0:
            return rows

        def col(path, k=0):
            off, dt, _ = lay.fields[path]
            o = off + k * dt.itemsize
            return buf[:, o:o + dt.itemsize].copy().view(dt)[:, 0]

        if self.use_header and ("header", "stamp", "sec") in lay.fields:
            stamps[rows] = col(("header", "stamp", "sec")).astype(np.int64) * 1_000_000_000 \
                + col(("header", "stamp", "nanosec")).astype(np.int64)
        for j, (fld, sel) in enumerate(self.wanted):
            path = _path_of(fld)
            off, dt, cnt = lay.fields[path]
            if sel is None:
                values[rows, j] = col(path) if cnt == 1 else np.nan
                continue
            if isinstance(sel, int):
                k = sel
            else:
                names = list(getattr(lay.template, "name", []))
                k = names.index(sel) if sel in names else cnt
            values[rows, j] = col(path, k) if 0 <= k < cnt else np.nan
        if xrows is not None:
            off, dt, cnt = lay.fields[("data",)]
            m = min(cnt, xrows.shape[1])
            if m:
                xrows[rows, :m] = buf[:, off:off + m * dt.itemsize].copy().view(dt)
        return rows

    # ---------------------------------------------------------------- results
    def result(self) -> tuple[np.ndarray, np.ndarray]:
        """(stamps (N,) int64 ns, values (N, len(wanted)) float64), file order."""
        self.flush()
        return self.cols.arrays()

    def extra_table(self) -> tuple[list[str], np.ndarray]:
        self.flush()
        width = len(self.labels or [])
        rows = [r for r in self.extra_rows if r.shape[1] == width]
        self.extra_rows = []
        return list(self.labels or []), (np.concatenate(rows) if rows else np.empty((0, width)))
