"""A bulk path for candump ``.log`` files: lines parsed and DBC signals decoded with numpy.

python-can's ``CanutilsLogReader`` and cantools stay the reference (docs/reading.md); this path
takes over only what it can do exactly, and steps aside otherwise:

- the file is read in blocks of whole lines; a block is taken only if every line has exactly
  the form ``(<time>) <channel> <id>#<hex data>[ R|T]`` with a 3- or 8-digit id without the
  error flag and an even number of data digits (no remote, CAN FD or error frame, no blank or
  odd line); the first block that is not so sends the whole file back to python-can;
- times are converted by numpy's string-to-float cast (correctly rounded, as ``float()``);
- a DBC message is decoded in bulk only when every signal the map takes from it is an integer,
  little-endian, byte-aligned 8, 16 or 32-bit field of a non-multiplexed message; a frame of
  another length than the DBC's, and every other message, goes to cantools frame by frame.

A test checks this path against python-can + cantools on every CAN fixture.
"""

from __future__ import annotations

import numpy as np

BLOCK = 2 * 2**20          # bytes of whole lines parsed together (its arrays: a few times this)

_HEX = np.full(256, 255, np.uint8)
for _k, _c in enumerate(b"0123456789abcdef"):
    _HEX[_c] = _k
for _k, _c in enumerate(b"ABCDEF"):
    _HEX[_c] = 10 + _k
CAN_ERR_FLAG = 0x20000000


class NotBulk(Exception):
    """The file holds something the bulk path does not take: python-can reads it."""


def _gather(a: np.ndarray, start: np.ndarray, width: int) -> np.ndarray:
    """(N, width) bytes of ``a`` from each ``start``."""
    if width == 0:
        return np.zeros((len(start), 0), np.uint8)
    return np.lib.stride_tricks.sliding_window_view(a, width)[start]


def _hex(chars: np.ndarray) -> np.ndarray:
    v = _HEX[chars]
    if (v == 255).any():
        raise NotBulk("not a hex digit")
    return v


def parse_block(block: bytes):
    """(times (N,), ids (N,), data lengths (N,), data (N, 8) uint8) of a block of whole lines."""
    a = np.frombuffer(block, np.uint8)
    if not len(a) or a[-1] != 10:
        raise NotBulk("block does not end a line")
    if (a >= 128).any() or (a == 13).any() or (a == 9).any():
        raise NotBulk("bytes python-can would treat otherwise")
    ends = np.flatnonzero(a == 10)
    starts = np.concatenate([[0], ends[:-1] + 1])
    n = len(ends)

    def one_per_line(ch):
        pos = np.flatnonzero(a == ch)
        if len(pos) != n:
            raise NotBulk(f"not one {chr(ch)!r} per line")
        if not ((pos > starts) & (pos < ends)).all():
            raise NotBulk(f"{chr(ch)!r} outside its line")
        return pos

    if (a[starts] != 40).any():                        # "("
        raise NotBulk("a line does not start with '('")
    rp = one_per_line(41)                              # ")"
    hs = one_per_line(35)                              # "#"
    sp = np.flatnonzero(a == 32)
    line_of = np.searchsorted(ends, sp)
    per = np.bincount(line_of, minlength=n)
    if not ((per == 2) | (per == 3)).all():
        raise NotBulk("not 2 or 3 spaces per line")
    first = np.searchsorted(line_of, np.arange(n))     # index in sp of each line's first space
    sp1, sp2 = sp[first], sp[first + 1]
    if (sp1 != rp + 1).any() or (sp2 >= hs).any() or (sp2 <= sp1 + 1).any():
        raise NotBulk("fields out of place")
    has_dir = per == 3
    data_end = ends.copy()
    if has_dir.any():
        sp3 = sp[first[has_dir] + 2]
        d = a[sp3 + 1]
        if (sp3 <= hs[has_dir]).any() or (ends[has_dir] != sp3 + 2).any() or \
                not np.isin(d, np.frombuffer(b"RrTt", np.uint8)).all():
            raise NotBulk("a direction field that is not R or T")
        data_end[has_dir] = sp3
    id_len = hs - sp2 - 1
    data_len = data_end - hs - 1
    ts_len = rp - starts - 1
    if not np.isin(id_len, (3, 8)).all() or (data_len % 2).any() or (data_len > 16).any() or (ts_len < 1).any():
        raise NotBulk("an id or data field of another length")
    times = np.empty(n)
    for w in np.unique(ts_len):
        k = np.flatnonzero(ts_len == w)
        txt = _gather(a, starts[k] + 1, int(w)).copy().view(f"S{int(w)}")[:, 0]
        try:
            times[k] = txt.astype(np.float64)
        except ValueError as err:
            raise NotBulk(str(err)) from None
    ids = np.empty(n, np.int64)
    for w in (3, 8):
        k = np.flatnonzero(id_len == w)
        if len(k):
            nib = _hex(_gather(a, sp2[k] + 1, w)).astype(np.int64)
            ids[k] = (nib << (4 * np.arange(w - 1, -1, -1))).sum(axis=1)
    if (ids & CAN_ERR_FLAG).any():
        raise NotBulk("an error frame")
    ids &= 0x1FFFFFFF
    data = np.zeros((n, 8), np.uint8)
    for w in np.unique(data_len):
        k = np.flatnonzero(data_len == w)
        if w:
            nib = _hex(_gather(a, hs[k] + 1, int(w)))
            data[k, : w // 2] = (nib[:, 0::2] << 4) | nib[:, 1::2]
    return times, ids, data_len // 2, data


def blocks(f):
    """Blocks of whole lines of a binary file."""
    rest = b""
    while True:
        chunk = f.read(BLOCK)
        if not chunk:
            if rest:
                yield rest if rest.endswith(b"\n") else rest + b"\n"
            return
        buf = rest + chunk
        cut = buf.rfind(b"\n") + 1
        if cut == 0:
            rest = buf
            continue
        rest = buf[cut:]
        yield buf[:cut]


def conversion(signal):
    """cantools' scaling of a DBC signal without its choices (the ``NamedSignalConversion`` of a
    signal with named values wraps one of these): Identity (the raw value), Linear or
    LinearInteger (``raw * scale + offset``)."""
    from cantools.database.conversion import BaseConversion

    return BaseConversion.factory(scale=signal.scale, offset=signal.offset, is_float=signal.is_float)


def steps(signal, spec) -> tuple[tuple[str, float], ...] | None:
    """The float64 steps from a DBC integer signal's raw value to its channel's SI value: cantools'
    ``raw * scale + offset`` (nothing for the identity), then the map's
    :func:`hydrolog.io.channelmap.to_si`, in the order they are computed (the steps of
    :mod:`hydrolog.io.scaled`); None for a float or a non-linear signal."""
    from cantools.database.conversion import IdentityConversion, LinearConversion, LinearIntegerConversion

    conv = conversion(signal)
    if signal.is_float or not isinstance(conv, (IdentityConversion, LinearConversion, LinearIntegerConversion)):
        return None
    out = [] if isinstance(conv, IdentityConversion) else [("*", float(conv.scale)), ("+", float(conv.offset))]
    if spec.scale != 1.0 or spec.offset != 0.0:
        out += [("*", float(spec.scale)), ("+", float(spec.offset))]
    if spec.factor != 1.0:
        out.append(("*", float(spec.factor)))
    return tuple(out)


def bulk_decoder(msg, signals: list[str]):
    """A numpy decoder ``data (N, L) uint8 -> values (N, len(signals))`` for the signals of
    ``msg``, or None when one of them is not an integer little-endian byte-aligned field."""
    from cantools.database.conversion import IdentityConversion, LinearConversion, LinearIntegerConversion

    if msg.is_multiplexed():
        return None
    plan = []
    for name in signals:
        s = msg.get_signal_by_name(name)
        conv = conversion(s)
        if s.byte_order != "little_endian" or s.start % 8 or s.length not in (8, 16, 32) or s.is_float \
                or s.start + s.length > 8 * msg.length or s.multiplexer_ids \
                or not isinstance(conv, (IdentityConversion, LinearConversion, LinearIntegerConversion)):
            return None
        dt = np.dtype(("<i" if s.is_signed else "<u") + str(s.length // 8))
        choices = np.array(sorted(int(k) for k in (s.choices or {})), np.int64)
        plan.append((s.start // 8, dt, float(conv.scale), float(conv.offset), choices,
                     isinstance(conv, IdentityConversion)))

    def decode(data: np.ndarray) -> np.ndarray:
        out = np.empty((len(data), len(plan)))
        for j, (byte, dt, scale, offset, choices, identity) in enumerate(plan):
            raw = data[:, byte:byte + dt.itemsize].copy().view(dt)[:, 0].astype(np.int64)
            v = raw.astype(np.float64) if identity else raw.astype(np.float64) * scale + offset
            if len(choices):
                v[np.isin(raw, choices)] = np.nan      # a named raw value (the DBC's "NaN")
            out[:, j] = v
        return out

    return decode
