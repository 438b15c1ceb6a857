"""What a log holds, for ``hydrolog inspect``: container listing, channel figures, what is missing.

:func:`inspect_log` never needs the log to be usable: it lists the container's topics (or
CAN frames, MAT variables, CSV columns) with their types and counts first, then tries the
channel map; when that fails the reason is kept and shown next to the listing, together with
what the map looks for.  Given a rig, the log is also checked against it by
:func:`hydrolog.io.plausibility.check_log`, the same checks ``hydrolog estimate`` makes first, so
both commands report the same findings (docs/verdicts.md).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import numpy as np
import pandas as pd

from hydrolog.errors import ConfigError, LogReadError
from hydrolog.io.channelmap import channel_kind, load_channel_map
from hydrolog.io.log import Log, MissingChannelsError, joint_columns
from hydrolog.io.plausibility import check_log
from hydrolog.io.registry import detect_format, read_log
from hydrolog.io.rosmsg import TopicInfo, compact

UNIT_OF_KIND = {"t": "s", "q": "rad", "qref": "rad", "pa": "Pa", "pb": "Pa", "ps": "Pa", "u": "V",
                "m_true": "kg"}
DEFAULT_MAP = {"mcap": "ros_default", "bag": "ros_default", "ros2": "ros_default",
               "db3": "ros_default", "mat": "quarc_default", "quarc-csv": "quarc_default",
               "can": "can_default", "csv": None}


@dataclass(frozen=True)
class ChannelStats:
    """One canonical column: finite samples, rate (Hz), range (SI unit), NaN runs (gaps)."""

    name: str
    unit: str
    count: int
    rate_hz: float | None
    min: float | None
    max: float | None
    nan_runs: int
    longest_nan_s: float


@dataclass(frozen=True)
class InspectResult:
    """What :func:`inspect_log` found.

    topics : the container's own listing; channels : per canonical column (empty if unusable)
    error : why the log cannot be read as a canonical log (None when it can)
    needs : use -> channels missing for it (estimation, tracking), each with where the map looks
    stats : format, duration_s, rows, sample_period_s, start_time, map
    plausibility : :class:`hydrolog.io.plausibility.Plausibility` against ``rig`` (None without
        a rig or a readable log); rig : the rig's name
    """

    path: str
    format: str
    topics: tuple[TopicInfo, ...]
    channels: tuple[ChannelStats, ...]
    issues: tuple[str, ...]
    needs: Mapping[str, tuple[str, ...]]
    error: str | None
    stats: Mapping[str, Any] = field(default_factory=dict)
    plausibility: Any = None
    rig: str | None = None

    @property
    def usable(self) -> bool:
        """Readable as a canonical log (whether its values make sense: :attr:`verdict`)."""
        return self.error is None

    @property
    def verdict(self) -> str:
        """"unusable" when unreadable or implausible throughout, "doubtful", or "ok"."""
        if self.error is not None:
            return "unusable"
        return self.plausibility.verdict if self.plausibility is not None else "ok"

    def to_frame(self) -> pd.DataFrame:
        """One row per canonical channel."""
        return pd.DataFrame([vars(c) for c in self.channels],
                            columns=[f for f in ChannelStats.__dataclass_fields__])

    def to_dict(self) -> dict[str, Any]:
        return {"path": self.path, "format": self.format, **dict(self.stats),
                # usable: readable and plausible for the rig; readable: the channel map found it all
                "usable": self.usable and self.verdict != "unusable", "readable": self.usable,
                "error": self.error, "verdict": self.verdict,
                "rig": self.rig,
                "findings": [f.to_dict() for f in self.plausibility.findings] if self.plausibility else [],
                "topics": [t.to_dict() for t in self.topics],
                "channels": [vars(c) for c in self.channels],
                "issues": list(self.issues), "needs": {k: list(v) for k, v in self.needs.items()}}


def container_topics(path, fmt: str, channel_map=None) -> list[TopicInfo]:
    """The container's own listing, whatever the map says."""
    if fmt == "mcap":
        from hydrolog.io.mcaplog import mcap_topics

        return mcap_topics(path)
    if fmt in ("bag", "ros2", "db3"):
        from hydrolog.io.bags import bag_topics

        return bag_topics(path)
    if fmt == "mat":
        from hydrolog.io.matlog import mat_topics

        return mat_topics(path)
    if fmt == "can":
        from hydrolog.io.canlog import can_topics

        return can_topics(path, channel_map)
    if fmt == "spill":
        from hydrolog.io.spill import spill_topics

        return spill_topics(path)
    return _csv_columns(path)


def _csv_columns(path) -> list[TopicInfo]:
    """CSV columns with their non-empty counts (header row, or 'column k' without one)."""
    try:
        frame = pd.read_csv(path, header=None, dtype=str, keep_default_na=False)
    except Exception as err:  # noqa: BLE001 - pandas parse errors of many kinds
        raise LogReadError(f"{path}: not a readable CSV: {type(err).__name__}: {err}") from err
    if frame.empty:
        raise LogReadError(f"{path}: empty CSV")
    first = list(frame.iloc[0])
    try:
        [float(x) for x in first]
        names, body = [f"column {k + 1}" for k in range(frame.shape[1])], frame
    except ValueError:
        names, body = [str(x) for x in first], frame.iloc[1:]
    return [TopicInfo(n, "column", int((body[c] != "").sum())) for n, c in zip(names, body.columns)]


def channel_stats(log: Log) -> list[ChannelStats]:
    t = log.t
    dur = log.duration
    out = []
    for c in log.frame.columns:
        v = log.frame[c].to_numpy(float)
        fin = np.isfinite(v)
        n = int(fin.sum())
        isn = ~fin
        runs = int(np.count_nonzero(isn[1:] & ~isn[:-1]) + (1 if len(isn) and isn[0] else 0))
        longest = 0.0
        if runs:
            edges = np.flatnonzero(np.diff(np.r_[0, isn.astype(np.int8), 0]))
            for a, b in zip(edges[::2], edges[1::2]):
                t_end = t[b] if b < len(t) else t[-1]
                longest = max(longest, float(t_end - t[a - 1] if a > 0 else t_end - t[0]))
        out.append(ChannelStats(c, UNIT_OF_KIND.get(channel_kind(c), ""), n,
                                (n - 1) / dur if n > 1 and dur > 0 else None,
                                float(np.min(v[fin])) if n else None,
                                float(np.max(v[fin])) if n else None, runs, longest))
    return out


def _needs(log: Log | None, cmap) -> dict[str, tuple[str, ...]]:
    n = len(cmap.joints) if cmap is not None else (log.n_joints if log is not None else 4)
    uses = {"estimation": joint_columns("q", n) + joint_columns("pa", n) + joint_columns("pb", n),
            "tracking": joint_columns("q", n) + joint_columns("qref", n)}
    have = set(log.frame.columns) if log is not None else set()
    out = {}
    for use, cols in uses.items():
        miss = [c for c in cols if c not in have]
        if not miss:
            continue
        groups: dict[str, list[str]] = {}
        for c in miss:
            groups.setdefault(channel_kind(c), []).append(c)
        where = []
        for kind, cs in groups.items():
            specs = [cmap.spec(c) for c in cs] if cmap is not None else [None]
            src = [s.where() for s in specs if s is not None]
            desc = (f"{src[0]}" + (f" ... {src[-1]}" if len(src) > 1 else "")) if src else "no map entry"
            where.append(f"{compact(cs)} <- {desc}")
        out[use] = tuple(where)
    return out


def inspect_log(path, channel_map=None, rig=None) -> InspectResult:
    """List what ``path`` holds and how far it is usable (see the module docstring); with a
    ``rig`` (hydrolog.rig.Rig), check it against the rig file as ``estimate`` does."""
    p = Path(path)
    fmt = detect_format(p)
    topics = container_topics(p, fmt, channel_map)   # LogReadError here: the file itself is bad
    error = None
    log = None
    try:
        log = read_log(p, channel_map)
    except MissingChannelsError as err:   # readable, but not usable: list it and say why
        error = " ".join(str(err).split())
    name = channel_map if channel_map is not None else DEFAULT_MAP.get(fmt)
    cmap = None
    if name is not None:
        try:
            cmap = load_channel_map(name)
        except ConfigError:
            cmap = None
    stats: dict[str, Any] = {"map": (log.meta.channel_map if log is not None else name)}
    if log is not None:
        stats.update(duration_s=log.duration, rows=len(log), sample_period_s=log.meta.sample_period,
                     start_time=log.meta.start_time, rig=log.meta.rig)
    plaus = None
    if rig is not None and log is not None:
        plaus = check_log(log, rig)
    return InspectResult(path=str(p), format=fmt, topics=tuple(topics),
                         channels=tuple(channel_stats(log)) if log is not None else (),
                         issues=tuple(log.meta.issues) if log is not None else (),
                         needs=_needs(log, cmap), error=error, stats=stats, plausibility=plaus,
                         rig=None if rig is None else rig.name)
