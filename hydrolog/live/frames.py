"""A per-frame fast path through one DBC message: its fields packed and unpacked as one Python
integer, the scaling done by cantools' own conversion objects (docs/live.md, "The DBC path").

cantools stays the reference.  :meth:`FrameLayout.of` builds a layout from cantools' database
objects (start bit, length, byte order, signedness, the signal's conversion, its range, the
message's padding), and only for what it can do exactly; it returns None for anything else,
and the caller then uses cantools (``Message.decode`` / ``Message.encode``):

- taken: an ordinary frame (not multiplexed, not a container) whose signals are integer
  fields, little- or big-endian, at any bit position, of 1 to 64 bits, inside the frame;
- not taken: float signals, multiplexed and container messages, a field that leaves the frame.

Per call, :meth:`FrameLayout.encode` steps aside (returns None, so cantools encodes and raises
its own error where it does) for a value that is not a finite number, a raw value that does
not fit its field, and, when strict, a value outside the signal's DBC range (cantools'
tolerance, ``|scale| * 1e-6``) or one on a named raw value (cantools skips the range check
there).  A test checks both directions against cantools on every message and signal of every
packaged DBC, on random values and raw frames (tests/live/test_frames.py).
"""

from __future__ import annotations

import math


class FrameLayout:
    """One DBC message's fields as shifts and masks of the frame read as one integer.

    Attributes
    ----------
    names : tuple of str, the message's signal names, in cantools' order (``msg.signals``)
    length : int, bytes
    """

    __slots__ = ("names", "length", "_fields", "_little", "_padding", "_convs")

    def __init__(self, msg, fields, padding: int):
        self.names = tuple(s.name for s in msg.signals)
        self.length = msg.length
        self._fields = fields
        self._little = all(f[0] for f in fields)
        self._padding = padding
        self._convs = tuple(f[5] for f in fields)

    @classmethod
    def of(cls, msg) -> "FrameLayout | None":
        """The layout of cantools message ``msg``, or None when it is not one this path takes."""
        if msg.is_multiplexed() or msg.is_container or not msg.signals:
            return None
        L = msg.length
        fields = []
        for s in msg.signals:
            if s.is_float or s.conversion.is_float or not 1 <= s.length <= 64 or s.multiplexer_ids:
                return None
            little = s.byte_order == "little_endian"
            if little:
                shift = s.start
            else:  # the field's most significant bit, counted from the frame's first bit
                msb = 8 * (s.start // 8) + (7 - s.start % 8)
                shift = 8 * L - msb - s.length
            if shift < 0 or shift + s.length > 8 * L:
                return None
            mask = (1 << s.length) - 1
            lo_raw, hi_raw = (-(1 << (s.length - 1)), (1 << (s.length - 1)) - 1) if s.is_signed else (0, mask)
            tol = abs(s.conversion.scale) * 1e-6
            lo = -math.inf if s.minimum is None else s.minimum - tol
            hi = math.inf if s.maximum is None else s.maximum + tol
            choices = frozenset(int(k) for k in (s.conversion.choices or {}))
            fields.append((little, shift, mask, s.is_signed, (lo_raw, hi_raw, lo, hi, choices), s.conversion))
        # unused bits as cantools pads them (padding=True): its own encoding of raw zeros
        zeros = msg.encode({s.name: 0 for s in msg.signals}, scaling=False, padding=True, strict=False)
        little = all(f[0] for f in fields)
        return cls(msg, fields, int.from_bytes(zeros, "little" if little else "big"))

    # ------------------------------------------------------------------ decode
    def decode(self, data: bytes) -> list:
        """The frame's scaled values in signal order, as ``Message.decode(data, decode_choices=True,
        scaling=True)`` gives them (a named raw value is cantools' NamedSignalValue).  ``data``
        must have the DBC's length (the caller checks)."""
        out = []
        xl = int.from_bytes(data, "little")
        xb = xl if self._little else int.from_bytes(data, "big")  # all little-endian: not read
        for little, shift, mask, signed, _, conv in self._fields:
            raw = ((xl if little else xb) >> shift) & mask
            if signed and raw > (mask >> 1):
                raw -= mask + 1
            out.append(conv.raw_to_scaled(raw, True))
        return out

    # ------------------------------------------------------------------ encode
    def encode(self, values, *, strict: bool) -> bytes | None:
        """The frame of scaled ``values`` (one per signal, in signal order), padded as
        ``Message.encode(..., scaling=True, padding=True, strict=strict)`` pads; None when this
        path steps aside for these values (see the module's notes): then use cantools."""
        xl = xb = 0
        for (little, shift, mask, signed, (lo_raw, hi_raw, lo, hi, choices), conv), v in zip(self._fields, values):
            if type(v) is not float and type(v) is not int:
                return None
            if not math.isfinite(v):
                return None
            raw = conv.numeric_scaled_to_raw(v)
            if raw < lo_raw or raw > hi_raw:
                return None
            if strict and (v < lo or v > hi or raw in choices):
                return None
            if little:
                xl |= (raw & mask) << shift
            else:
                xb |= (raw & mask) << shift
        L = self.length
        if self._little:
            return (self._padding | xl).to_bytes(L, "little")
        return ((self._padding | xb) | int.from_bytes(xl.to_bytes(L, "little"), "big")).to_bytes(L, "big")
