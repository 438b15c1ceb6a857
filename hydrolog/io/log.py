"""The canonical Log (docs/design.md): a time-indexed table in SI units plus metadata.

Columns: ``t`` (s, strictly increasing), ``q1..qn`` (rad), ``pa1..pan`` and ``pb1..pbn``
(Pa), optional ``ps`` (Pa), ``u1..un`` (V), ``qref1..qrefn`` (rad), ``m_true`` (kg).
"""

from __future__ import annotations

import dataclasses
import re
from dataclasses import dataclass, field
from typing import Any, Iterable

import numpy as np
import pandas as pd

from hydrolog.errors import LogReadError

_PER_JOINT = ("q", "pa", "pb", "u", "qref")

#: how a reader's issue about a clock that went back begins after the channel name
#: (hydrolog.io.align drops the stretch and marks the break; hydrolog.io.plausibility reports it)
TIME_WENT_BACK = "time went back"


class MissingChannelsError(LogReadError):
    """The file reads, but lacks channels a command or a map requires (not a corrupt file)."""


def joint_columns(prefix: str, n: int) -> list[str]:
    """``['q1', ..., 'qn']`` for prefix ``'q'``."""
    return [f"{prefix}{i}" for i in range(1, n + 1)]


def canonical_order(columns: Iterable[str]) -> list[str]:
    """Sort columns into the docs/design.md order: t, q, pa, pb, ps, u, qref, m_true, others."""
    cols = list(columns)
    rank = {"t": (0, 0)}
    for k, p in enumerate(_PER_JOINT):
        for c in cols:
            m = re.fullmatch(rf"{p}(\d+)", c)
            if m:
                rank[c] = (1 + k + (3 if p in ("u", "qref") else 0), int(m.group(1)))
    rank["ps"] = (4, 0)
    rank["m_true"] = (9, 0)
    return sorted(cols, key=lambda c: rank.get(c, (10, cols.index(c))))


@dataclass(frozen=True)
class LogMeta:
    """What a Log knows about itself.

    start_time : float or None, s since the Unix epoch of the first sample
    source : path of the file it was read from; format : reader's name ("csv", "mcap", ...)
    rig : rig name if recorded; sample_period : s (median spacing of t)
    channel_map : name or path of the map used; issues : what the reader found wrong
    warnings : what the reader could not read at all (a file cut short: up to where it read),
        one sentence each; commands show them as ``Warning:`` lines (docs/reading.md)
    extra : anything else a format carries (kept through round trips where it can)
    """

    start_time: float | None = None
    source: str = ""
    format: str = ""
    rig: str | None = None
    sample_period: float | None = None
    channel_map: str | None = None
    issues: tuple[str, ...] = ()
    warnings: tuple[str, ...] = ()
    extra: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        d["issues"] = list(self.issues)
        d["warnings"] = list(self.warnings)
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "LogMeta":
        known = {f.name for f in dataclasses.fields(cls)}
        kw = {k: v for k, v in d.items() if k in known}
        kw["issues"] = tuple(kw.get("issues", ()))
        kw["warnings"] = tuple(kw.get("warnings") or ())
        kw["extra"] = dict(kw.get("extra") or {})
        return cls(**kw)


@dataclass(frozen=True)
class Log:
    """A log in the canonical schema.

    frame : pandas.DataFrame with the docs/design.md columns (SI units), index 0..N-1
    meta : LogMeta
    """

    frame: pd.DataFrame
    meta: LogMeta = field(default_factory=LogMeta)

    # ----------------------------------------------------------- shape
    @property
    def n_joints(self) -> int:
        return sum(1 for c in self.frame.columns if re.fullmatch(r"q\d+", c))

    def __len__(self) -> int:
        return len(self.frame)

    @property
    def t(self) -> np.ndarray:
        return self.frame["t"].to_numpy(float)

    @property
    def duration(self) -> float:
        t = self.t
        return float(t[-1] - t[0]) if len(t) else 0.0

    def has(self, *columns: str) -> bool:
        return all(c in self.frame.columns for c in columns)

    def block(self, prefix: str) -> np.ndarray:
        """The per-joint columns of ``prefix`` as an array, shape (N, n)."""
        cols = joint_columns(prefix, self.n_joints)
        self.require(cols, what=f"'{prefix}' channels")
        return self.frame[cols].to_numpy(float)

    def require(self, columns: Iterable[str], what: str = "this command") -> None:
        """Raise LogReadError naming every missing column (and what the log does have)."""
        missing = [c for c in columns if c not in self.frame.columns]
        if missing:
            have = ", ".join(self.frame.columns) or "nothing"
            src = self.meta.source or "log"
            topics = self.meta.extra.get("source_topics") if isinstance(self.meta.extra, dict) else None
            held = ""
            if topics and self.meta.format not in ("csv",):
                held = "; the file holds: " + ", ".join(f"{k} ({v})" for k, v in topics.items())
            raise MissingChannelsError(f"{src}: missing channels {', '.join(missing)} needed for {what}; "
                               f"the log has: {have}{held}")

    def require_estimation(self) -> None:
        n = self.n_joints
        if n == 0:
            self.require(["q1"], what="estimation")
        self.require(["t"] + joint_columns("q", n) + joint_columns("pa", n) + joint_columns("pb", n),
                     what="estimation")

    def with_meta(self, **changes) -> "Log":
        return dataclasses.replace(self, meta=dataclasses.replace(self.meta, **changes))

    def validate(self) -> "Log":
        """Check the schema: ``t`` present, finite and strictly increasing.  Returns self."""
        src = self.meta.source or "log"
        if "t" not in self.frame.columns:
            raise LogReadError(f"{src}: no time column 't'")
        t = self.t
        if len(t) == 0:
            raise LogReadError(f"{src}: the log holds no samples")
        if not np.all(np.isfinite(t)):
            raise LogReadError(f"{src}: time column holds NaN or infinite values")
        if len(t) > 1 and not np.all(t[1:] > t[:-1]):      # finite: the same as diff > 0
            raise LogReadError(f"{src}: time is not strictly increasing")
        return self
