"""Channel maps: where each canonical channel sits in a foreign file, and in which unit.

A map (``recipes/maps/*.toml``) is read here and nowhere else, into frozen dataclasses.
One entry names a canonical column (``q1``, ``pa3``, ``m_true``...) or a per-joint template
(``q{i}``, expanded over the map's joints: ``{i}`` is 1-based, ``{i0}`` 0-based, ``{joint}``
the joint's name) and where it comes from:

- ROS / MCAP: ``topic`` and ``field``; ``position[{joint}]`` picks a JointState element by
  joint name, ``data[{i0}]`` an array element by index;
- QUARC MAT / CSV: ``row`` (1-based MAT row = CSV column; row 1 is time), or ``column`` (a
  CSV header name);
- CAN: ``message`` and ``signal`` of the DBC named by the map's ``dbc``.

Each entry has a ``unit`` (rad, deg, Pa, bar, MPa, kPa, V, mV, kg...), converted to SI by
the reader.  ``[time]`` says which clock the table is put on and how far interpolation may
bridge (see :mod:`hydrolog.io.align`).
"""

from __future__ import annotations

import re
import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path

from hydrolog import recipes
from hydrolog.errors import ConfigError

#: the packaged maps and DBC files (names are looked up on the whole recipe search path)
MAPS_DIR = recipes.RECIPES / "maps"
DBC_DIR = recipes.RECIPES / "dbc"

#: unit -> (SI unit, factor): value_SI = value * factor
UNITS: dict[str, tuple[str, float]] = {
    "rad": ("rad", 1.0), "mrad": ("rad", 1e-3), "deg": ("rad", 3.141592653589793 / 180.0),
    "Pa": ("Pa", 1.0), "kPa": ("Pa", 1e3), "MPa": ("Pa", 1e6), "bar": ("Pa", 1e5),
    "mbar": ("Pa", 1e2), "psi": ("Pa", 6894.757293168361),
    "V": ("V", 1.0), "mV": ("V", 1e-3),
    "kg": ("kg", 1.0), "g": ("kg", 1e-3),
    "s": ("s", 1.0), "ms": ("s", 1e-3), "us": ("s", 1e-6), "ns": ("s", 1e-9),
    "1": ("1", 1.0),
}

#: default plausible range per channel kind (SI), beyond which a value is out of range
DEFAULT_RANGES: dict[str, tuple[float, float]] = {
    # angles: two turns either way in degrees, so that a log in degrees reaches the rig-aware
    # check (hydrolog.io.plausibility), which knows each joint's reach and names the unit
    "q": (-720.0, 720.0),
    "qref": (-720.0, 720.0),
    "pa": (-1.0e6, 1.0e8),           # Pa: -10 bar (sensor offset) .. 1000 bar
    "pb": (-1.0e6, 1.0e8),
    "ps": (-1.0e6, 1.0e8),
    "u": (-100.0, 100.0),            # V: an order beyond +-10 V valves
    "m_true": (0.0, 1.0e4),          # kg
}


def to_si(v, scale: float, offset: float, factor: float, *, inplace: bool = False):
    """Stored value(s) -> SI: ``(v * scale + offset) * factor``, skipping the identities (so that
    a value in SI comes through bit-exact).  Every reader and live mode convert with this.
    ``inplace``: ``v`` is a float64 array the caller gives up, converted in its own memory (the
    same operations in the same order, so the same values)."""
    if inplace:
        import numpy as np

        if scale != 1.0 or offset != 0.0:
            np.multiply(v, scale, out=v)
            np.add(v, offset, out=v)
        if factor != 1.0:
            np.multiply(v, factor, out=v)
        return v
    if scale != 1.0 or offset != 0.0:
        v = v * scale + offset
    if factor != 1.0:
        v = v * factor
    return v


def from_si(v, scale: float, offset: float, factor: float):
    """Inverse of :func:`to_si` (writers, the valve command)."""
    if factor != 1.0:
        v = v / factor
    if scale != 1.0 or offset != 0.0:
        v = (v - offset) / scale
    return v


def channel_kind(channel: str) -> str:
    """``'pa3'`` -> ``'pa'``; ``'m_true'`` -> ``'m_true'``."""
    m = re.fullmatch(r"([a-z_]+?)(\d+)", channel)
    return m.group(1) if m else channel


@dataclass(frozen=True)
class ChannelSpec:
    """One canonical channel and where a reader finds it.

    channel : canonical column name (expanded), e.g. ``"q1"``
    unit : unit of the stored value (a key of :data:`UNITS`)
    topic, field, select : ROS/MCAP topic, message field and element (joint name or int index)
    row : MAT row / CSV column, 1-based (row 1 = time); column : CSV header name
    message, signal : CAN message and signal names in the DBC
    scale, offset : stored -> unit: value_unit = stored * scale + offset
    required : the log is unusable without it (reading fails, naming what the file has)
    lo, hi : plausible range in SI; None takes :data:`DEFAULT_RANGES`
    """

    channel: str
    unit: str = "1"
    topic: str | None = None
    field: str | None = None
    select: str | int | None = None
    row: int | None = None
    column: str | None = None
    message: str | None = None
    signal: str | None = None
    scale: float = 1.0
    offset: float = 0.0
    required: bool = False
    lo: float | None = None
    hi: float | None = None

    @property
    def factor(self) -> float:
        return UNITS[self.unit][1]

    def to_si(self, values, *, inplace: bool = False):
        """Stored values (any array) -> SI float64 array (``inplace``: see :func:`to_si`)."""
        import numpy as np

        return to_si(np.asarray(values, dtype=float), self.scale, self.offset, self.factor,
                     inplace=inplace)

    def from_si(self, values):
        """Inverse of :meth:`to_si` (writers)."""
        import numpy as np

        return from_si(np.asarray(values, dtype=float), self.scale, self.offset, self.factor)

    @property
    def range(self) -> tuple[float, float]:
        lo, hi = DEFAULT_RANGES.get(channel_kind(self.channel), (-float("inf"), float("inf")))
        return (lo if self.lo is None else self.lo, hi if self.hi is None else self.hi)

    def where(self) -> str:
        """Human description of the source, for messages."""
        if self.topic:
            sel = "" if self.select is None else f"[{self.select}]"
            return f"{self.topic} {self.field or ''}{sel}".strip()
        if self.signal:
            return f"CAN {self.message}.{self.signal}" if self.message else f"CAN signal {self.signal}"
        if self.column:
            return f"column '{self.column}'"
        if self.row is not None:
            return f"row {self.row}"
        return "?"


@dataclass(frozen=True)
class TimeConfig:
    """Which clock the table is put on.

    source : ``"header"`` (message header stamps, record time for messages without a header)
        or ``"record"`` (the time the recorder logged each message)
    reference : canonical channel whose stamps define the rows (the joint angles by default)
    max_gap : s, widest stamp interval that interpolation may bridge; beyond it: NaN, reported
    row : MAT row / CSV column of time (1-based); column : CSV header name of time
    unit : unit of the stored time (s, ms, us, ns)
    """

    source: str = "header"
    reference: str = "q1"
    max_gap: float = 0.1
    row: int = 1
    column: str | None = None
    unit: str = "s"


@dataclass(frozen=True)
class ChannelMap:
    """A whole map: joints, the time rule, the channels, and format-specific extras.

    column_topics : ROS/MCAP topic prefix under which every column the map does not place is one
        named std_msgs/Float64 topic, and events are on ``<prefix>/events`` (hydrolog/io/tracetopics.py)
    extra_topic : ROS/MCAP topic of Float64MultiArray whose layout labels name further columns
        (read only: how files written by earlier hydrolog versions carry those columns)
    meta_topic : ROS topic of std_msgs/String holding the LogMeta JSON (bags)
    dbc : DBC file (CAN maps), absolute or relative to recipes/dbc/ or to the map
    variable : MAT variable holding the QUARC matrix (None: the only 2-D numeric one)
    """

    name: str
    joints: tuple[str, ...]
    channels: tuple[ChannelSpec, ...]
    time: TimeConfig = field(default_factory=TimeConfig)
    source: str = ""
    extra_topic: str | None = None
    column_topics: str | None = None
    meta_topic: str | None = None
    dbc: str | None = None
    variable: str | None = None

    def spec(self, channel: str) -> ChannelSpec | None:
        for s in self.channels:
            if s.channel == channel:
                return s
        return None

    @property
    def required(self) -> tuple[str, ...]:
        return tuple(s.channel for s in self.channels if s.required)

    def topics(self) -> tuple[str, ...]:
        seen = []
        for s in self.channels:
            if s.topic and s.topic not in seen:
                seen.append(s.topic)
        return tuple(seen)

    def dbc_path(self) -> Path | None:
        if not self.dbc:
            return None
        p = Path(self.dbc)
        for cand in (p, Path(self.source).parent / p if self.source else p):
            if cand.is_file():
                return cand
        name = p.stem if p.suffix == ".dbc" and len(p.parts) == 1 else p
        cand = recipes.resolve(name, "dbc")
        if cand.is_file():
            return cand
        where = ", ".join(str(d / "dbc") for d, _ in recipes.search_path())
        raise ConfigError(f"{self.source or self.name}: dbc '{self.dbc}' not found "
                          f"(looked beside the map and in {where})")

    def with_dbc(self, dbc) -> "ChannelMap":
        return replace(self, dbc=str(dbc))


_SPEC_KEYS = {"channel", "unit", "topic", "field", "row", "column", "message", "signal", "scale",
              "offset", "required", "min", "max"}
_TIME_KEYS = {"source", "reference", "max_gap", "row", "column", "unit"}
_TOP_KEYS = {"name", "description", "joints", "time", "channels", "extra_topic", "meta_topic", "dbc",
             "variable", "column_topics"}


def _expand(template, i: int, joint: str):
    if isinstance(template, str):
        return template.replace("{i}", str(i)).replace("{i0}", str(i - 1)).replace("{joint}", joint)
    if isinstance(template, list):
        return template[i - 1]
    return template


def _parse_field(text: str | None, where: str):
    """``"position[j1]"`` -> ("position", "j1"); ``"data[2]"`` -> ("data", 2)."""
    if text is None:
        return None, None
    m = re.fullmatch(r"([A-Za-z_][\w.]*)(?:\[([^\]]+)\])?", text.strip())
    if not m:
        raise ConfigError(f"{where}: bad field '{text}' (want name, name[index] or name[joint])")
    sel = m.group(2)
    if sel is not None and re.fullmatch(r"-?\d+", sel):
        sel = int(sel)
    return m.group(1), sel


def parse_channel_map(data: dict, source: str = "") -> ChannelMap:
    """Build a :class:`ChannelMap` from a TOML table; bad keys are named."""
    where = source or "channel map"
    unknown = set(data) - _TOP_KEYS
    if unknown:
        raise ConfigError(f"{where}: unknown key(s) {', '.join(sorted(unknown))}")
    joints = data.get("joints", ["j1", "j2", "j3", "j4"])
    if not isinstance(joints, list) or not joints or not all(isinstance(j, str) for j in joints):
        raise ConfigError(f"{where}: 'joints' must be a non-empty list of joint names")
    tdata = data.get("time", {})
    if not isinstance(tdata, dict):
        raise ConfigError(f"{where}: [time] must be a table")
    bad = set(tdata) - _TIME_KEYS
    if bad:
        raise ConfigError(f"{where}: unknown key(s) in [time]: {', '.join(sorted(bad))}")
    try:
        tcfg = TimeConfig(**tdata)
    except TypeError as err:
        raise ConfigError(f"{where}: [time]: {err}") from err
    if tcfg.source not in ("header", "record"):
        raise ConfigError(f"{where}: time.source must be 'header' or 'record', not '{tcfg.source}'")
    if tcfg.unit not in UNITS or UNITS[tcfg.unit][0] != "s":
        raise ConfigError(f"{where}: time.unit '{tcfg.unit}' is not a time unit")
    if not (isinstance(tcfg.max_gap, (int, float)) and tcfg.max_gap > 0):
        raise ConfigError(f"{where}: time.max_gap must be a positive number of seconds")
    specs: list[ChannelSpec] = []
    entries = data.get("channels", [])
    if not isinstance(entries, list):
        raise ConfigError(f"{where}: 'channels' must be an array of tables ([[channels]])")
    for k, e in enumerate(entries):
        ew = f"{where}: channels[{k}]"
        if not isinstance(e, dict) or "channel" not in e:
            raise ConfigError(f"{ew}: each entry needs a 'channel'")
        bad = set(e) - _SPEC_KEYS
        if bad:
            raise ConfigError(f"{ew}: unknown key(s) {', '.join(sorted(bad))}")
        unit = e.get("unit", "1")
        if unit not in UNITS:
            raise ConfigError(f"{ew}: unknown unit '{unit}'; known: {', '.join(UNITS)}")
        per_joint = "{i}" in e["channel"] or "{joint}" in e["channel"]
        for i, jn in (enumerate(joints, 1) if per_joint else [(1, joints[0])]):
            fld, sel = _parse_field(_expand(e.get("field"), i, jn), ew)
            try:
                specs.append(ChannelSpec(
                    channel=_expand(e["channel"], i, jn), unit=unit,
                    topic=_expand(e.get("topic"), i, jn), field=fld, select=sel,
                    row=_expand(e.get("row"), i, jn) if not isinstance(e.get("row"), int)
                    else e["row"] + (i - 1) * per_joint,
                    column=_expand(e.get("column"), i, jn), message=_expand(e.get("message"), i, jn),
                    signal=_expand(e.get("signal"), i, jn), scale=float(e.get("scale", 1.0)),
                    offset=float(e.get("offset", 0.0)), required=bool(e.get("required", False)),
                    lo=e.get("min"), hi=e.get("max")))
            except (TypeError, ValueError) as err:
                raise ConfigError(f"{ew}: {err}") from err
    names = [s.channel for s in specs]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ConfigError(f"{where}: channel(s) mapped twice: {', '.join(dup)}")
    for s in specs:
        if s.row is not None and (not isinstance(s.row, int) or s.row < 1):
            raise ConfigError(f"{where}: {s.channel}: row must be an integer >= 1")
    return ChannelMap(name=str(data.get("name", Path(source).stem if source else "map")),
                      joints=tuple(joints), channels=tuple(specs), time=tcfg, source=source,
                      extra_topic=data.get("extra_topic"), meta_topic=data.get("meta_topic"),
                      column_topics=data.get("column_topics"),
                      dbc=data.get("dbc"), variable=data.get("variable"))


def load_channel_map(path_or_name) -> ChannelMap:
    """Read a map from a path, or a name in recipes/maps/ (``"ros_default"``)."""
    if isinstance(path_or_name, ChannelMap):
        return path_or_name
    p = Path(path_or_name)
    if not p.is_file():
        name = p.stem if p.suffix == ".toml" and len(p.parts) == 1 else path_or_name
        p = recipes.find(name, "maps", "channel map")
    try:
        data = tomllib.loads(p.read_text())
    except (tomllib.TOMLDecodeError, UnicodeDecodeError, OSError) as err:
        raise ConfigError(f"{p}: {err}") from err
    return parse_channel_map(data, str(p))


def map_label(cmap: ChannelMap) -> str:
    """The map's name when it is a packaged one, else its path (for LogMeta)."""
    if not cmap.source or recipes.is_packaged(cmap.source):
        return cmap.name
    return cmap.source


def resolve_map(channel_map, default: str) -> ChannelMap:
    """The map a reader uses: the caller's (path, name or ChannelMap) or the format's default."""
    return load_channel_map(channel_map if channel_map is not None else default)
