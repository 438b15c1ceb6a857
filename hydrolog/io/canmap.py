"""The one CAN resolver: DBC signals <-> canonical channels, for the CAN log reader and writer,
the converter and live mode alike (docs/reading.md, "CAN").

A :class:`Route` ties one DBC signal to one canonical channel with its conversion to SI
(``SI = (decoded * scale + offset) * factor``; decoded = cantools' scaled value).  Routes
come from a channel map's ``message`` / ``signal`` entries (:func:`routes_from_map`), or, with
no map, from the DBC's signal names (:func:`routes_from_dbc`: a signal named like a canonical
channel, in the unit its DBC entry states).  One unit table (:data:`hydrolog.io.channelmap.UNITS`)
and one set of rules, so that a map that reads a log offline also runs live:

- an entry that names a message needs that message in the DBC, carrying the signal;
- an entry without a message needs its signal in exactly one DBC message;
- anything else is a :class:`~hydrolog.errors.ConfigError` naming the map, the DBC, the entry
  and what the DBC does have.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from hydrolog.errors import ConfigError
from hydrolog.io.channelmap import UNITS, ChannelMap, from_si, to_si

#: canonical channels a DBC signal may be named after (per joint i: q, pa, pb, qref, u)
_PER_JOINT = ("q", "pa", "pb", "qref", "u")


@dataclass(frozen=True)
class Route:
    """One DBC signal as one canonical channel.

    message, signal : DBC names; channel : canonical column (``q1``...); frame_id : the message's
    scale, offset : decoded -> the entry's unit (``value = decoded * scale + offset``)
    factor : the entry's unit -> SI (``UNITS[unit][1]``)
    """

    message: str
    signal: str
    channel: str
    factor: float = 1.0
    scale: float = 1.0
    offset: float = 0.0
    frame_id: int = 0

    def to_si(self, v):
        """Decoded DBC value(s) -> SI (:func:`hydrolog.io.channelmap.to_si`)."""
        return to_si(v, self.scale, self.offset, self.factor)

    def from_si(self, v):
        """SI value(s) -> the decoded DBC value (writers, the valve command)."""
        return from_si(v, self.scale, self.offset, self.factor)


def unit_factor(unit: str | None, where: str) -> float:
    """SI factor of a DBC unit string, from the one unit table (case as written, else any case)."""
    u = (unit or "").strip()
    if u in UNITS:
        return UNITS[u][1]
    by_lower = {k.lower(): v for k, v in UNITS.items()}
    if u.lower() in by_lower and sum(k.lower() == u.lower() for k in UNITS) == 1:
        return by_lower[u.lower()][1]
    raise ConfigError(f"{where}: unknown unit '{unit}'; known: {', '.join(UNITS)}")


def load_dbc(path) -> object:
    """The cantools database of ``path``; a missing or unreadable file is a ConfigError naming it."""
    import cantools

    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"{path}: no such DBC file")
    try:
        return cantools.database.load_file(str(path))
    except Exception as err:  # noqa: BLE001 - cantools parse errors of many kinds
        raise ConfigError(f"{path}: not a readable DBC: {type(err).__name__}: {err}") from err


def map_dbc(cmap: ChannelMap, dbc=None):
    """(database, path) of the map's DBC (or ``dbc``)."""
    path = Path(dbc) if dbc is not None else cmap.dbc_path()
    if path is None:
        raise ConfigError(f"{cmap.source or cmap.name}: a CAN map needs 'dbc'")
    return load_dbc(path), path


def _signals(db) -> str:
    names = sorted({s.name for m in db.messages for s in m.signals})
    return ", ".join(names) or "no signals"


def routes_from_map(cmap: ChannelMap, db, dbc_path=None) -> list[Route]:
    """Routes of every CAN entry (``signal``, optional ``message``) of ``cmap`` (rules above)."""
    where = cmap.source or cmap.name
    dbc = f"the DBC {dbc_path}" if dbc_path is not None else "the DBC"
    routes = []
    for spec in cmap.channels:
        if not spec.signal:
            continue
        if spec.message:
            try:
                msg = db.get_message_by_name(spec.message)
                msg.get_signal_by_name(spec.signal)
            except KeyError:
                raise ConfigError(f"{where}: {dbc} has no signal {spec.message}.{spec.signal} "
                                  f"(for {spec.channel}); it has {_signals(db)}") from None
        else:
            carriers = [m for m in db.messages if any(sg.name == spec.signal for sg in m.signals)]
            if len(carriers) != 1:
                if not carriers:
                    raise ConfigError(f"{where}: {dbc} has no signal {spec.signal} (for {spec.channel}); "
                                      f"it has {_signals(db)}")
                raise ConfigError(f"{where}: signal {spec.signal} (for {spec.channel}) is in "
                                  f"{len(carriers)} DBC messages: {', '.join(m.name for m in carriers)}; "
                                  f"name the message")
            msg = carriers[0]
        routes.append(Route(msg.name, spec.signal, spec.channel, spec.factor, spec.scale, spec.offset,
                            msg.frame_id))
    return routes


def routes_from_dbc(db, n: int) -> list[Route]:
    """Routes by signal name: a DBC signal named ``q1`` (any case) is channel ``q1``, in the unit
    its DBC entry states."""
    wanted = {f"{k}{i}" for k in _PER_JOINT for i in range(1, n + 1)} | {"ps"}
    routes = []
    for msg in db.messages:
        for sig in msg.signals:
            ch = sig.name.lower()
            if ch in wanted:
                routes.append(Route(msg.name, sig.name, ch, unit_factor(sig.unit, f"DBC signal {msg.name}.{sig.name}"),
                                    frame_id=msg.frame_id))
    return routes
