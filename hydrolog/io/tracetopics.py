"""Where hydrolog's ROS writers (MCAP, ROS 1 and ROS 2 bags) put the columns the channel map does
not place, so that Foxglove and PlotJuggler show every quantity by name.

Each such column is one ``std_msgs/msg/Float64`` topic under the map's ``column_topics`` prefix
(``/hydrolog`` in ``recipes/maps/ros_default.toml``), stamped on the log's own time base
(``start_time + t``):

==================  ================================  ==========================================
column              topic                             meaning
==================  ================================  ==========================================
``m_hat``           ``/hydrolog/payload/mass``        payload estimate, kg
``m_lo``, ``m_hi``  ``/hydrolog/payload/ci95_low``,   its 95 % interval, kg
                    ``/hydrolog/payload/ci95_high``
``m_true``          ``/hydrolog/payload/true_mass``   the true payload (simulated logs), kg
``theta_<name>``    ``/hydrolog/theta/<name>``        each estimated parameter of eq. 6
``excitation``      ``/hydrolog/excitation``          how well the data excite the payload
``t``               ``/hydrolog/log_time``            the exact float64 ``t`` (s since the start)
any other ``c``     ``/hydrolog/c``                   (``ucmd1``, ... in replay traces)
==================  ================================  ==========================================

Load-change and other events (a trace's ``meta.extra["events"]``) go on ``/hydrolog/events``, one
``std_msgs/msg/String`` per event whose ``data`` is the event as JSON (``{"t": ..., "kind":
"load_change", ...}``), stamped at the event's time.  The readers map these topics back to the
columns (:func:`column_of`); the events come back from the stored LogMeta.  See docs/design.md,
"Traces".
"""

from __future__ import annotations

FLOAT64 = "std_msgs/msg/Float64"

#: columns with a topic of their own name (relative to the prefix)
NAMED: dict[str, str] = {
    "m_hat": "payload/mass",
    "m_lo": "payload/ci95_low",
    "m_hi": "payload/ci95_high",
    "m_true": "payload/true_mass",
    "excitation": "excitation",
    "t": "log_time",
}
_BY_TOPIC = {v: k for k, v in NAMED.items()}

#: the events' topic (relative to the prefix)
EVENTS = "events"

#: names under the prefix that are not columns (the events, the bags' LogMeta, the old packed array)
RESERVED = ("events", "meta", "extra", "payload", "theta")


def topic_of(column: str, prefix: str) -> str:
    """The topic of ``column`` under ``prefix``.

    Raises
    ------
    ValueError
        A column whose plain topic would clash with a reserved name (``events``, ``meta``...).
    """
    if column in NAMED:
        rel = NAMED[column]
    elif column.startswith("theta_") and len(column) > 6:
        rel = f"theta/{column[6:]}"
    elif column in RESERVED or "/" in column or not column:
        raise ValueError(f"column '{column}' cannot be written as a topic under {prefix}")
    else:
        rel = column
    return f"{prefix.rstrip('/')}/{rel}"


def events_topic(prefix: str) -> str:
    return f"{prefix.rstrip('/')}/{EVENTS}"


def column_of(topic: str, prefix: str) -> str | None:
    """The column a topic under ``prefix`` carries, or None for any other topic."""
    head = prefix.rstrip("/") + "/"
    if not topic.startswith(head):
        return None
    rel = topic[len(head):]
    if rel in _BY_TOPIC:
        return _BY_TOPIC[rel]
    if rel.startswith("theta/") and len(rel) > 6 and "/" not in rel[6:]:
        return f"theta_{rel[6:]}"
    if rel and "/" not in rel and rel not in RESERVED:
        return rel
    return None
