"""hydrolog's own CSV: the canonical table as it stands, metadata in ``<name>.meta.json``."""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd

from hydrolog.errors import LogReadError
from hydrolog.io.log import Log, canonical_order
from hydrolog.io.atomic import atomic_file


def meta_path(path: Path) -> Path:
    path = Path(path)
    return path.with_name(path.stem + ".meta.json")


def write_csv_log(log: Log, path) -> None:
    path = Path(path)
    frame = log.frame[canonical_order(log.frame.columns)]
    d = log.meta.to_dict()
    d["extra"] = {k: v for k, v in d["extra"].items() if k != "source_topics"}
    with atomic_file(path) as tmp, atomic_file(meta_path(path)) as tmp_meta:
        frame.to_csv(tmp, index=False, float_format="%.17g")
        tmp_meta.write_text(json.dumps(d, indent=2, default=str))


def read_csv_log(path, channel_map=None) -> Log:
    """hydrolog's CSV: header row of canonical names, SI units, sidecar ``<name>.meta.json``.

    The columns go through the same checks as every reader (:mod:`hydrolog.io.align`: repeated
    or out-of-order times, NaN and out-of-range values reported, gaps reported).  With a
    ``channel_map``, columns are taken by the map's ``column`` names (or ``row`` numbers) and
    units instead, which reads any CSV with a header.
    """
    from hydrolog.io.channelmap import resolve_map
    from hydrolog.io.matlog import _from_rows
    from hydrolog.io.rosmsg import TopicInfo

    path = Path(path)
    try:
        frame = pd.read_csv(path)
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError, ValueError) as err:
        raise LogReadError(f"{path}: not a readable CSV log: {err}") from err
    except OSError as err:
        raise LogReadError(f"{path}: {err}") from err
    bad = [c for c in frame.columns if not pd.api.types.is_numeric_dtype(frame[c].dtype)]
    if bad:
        raise LogReadError(f"{path}: non-numeric columns {', '.join(map(str, bad))}")
    if len(frame) == 0:
        raise LogReadError(f"{path}: the log holds no samples")
    cols = [str(c) for c in frame.columns]
    dup = sorted({c for c in cols if cols.count(c) > 1})
    if dup:
        raise LogReadError(f"{path}: repeated column name(s) {', '.join(dup)}")
    topics = [TopicInfo(c, "column", int(frame[c].notna().sum())) for c in cols]
    meta_json = None
    mp = meta_path(path)
    if mp.exists():
        try:
            meta_json = mp.read_text()
            json.loads(meta_json)
        except (json.JSONDecodeError, OSError, UnicodeDecodeError) as err:
            raise LogReadError(f"{mp}: bad metadata sidecar: {err}") from err
    if channel_map is not None:
        cmap = resolve_map(channel_map, "quarc_default")
        log = _from_rows(frame.to_numpy(float).T, None, cmap, path, "csv", meta_json, topics, [],
                         header=cols)
    else:
        if "t" not in cols:
            raise LogReadError(f"{path}: no time column 't'")
        order = ["t"] + [c for c in cols if c != "t"]
        cmap = resolve_map(None, "quarc_default")
        log = _from_rows(frame[order].to_numpy(float).T, order, cmap, path, "csv", meta_json, topics,
                         [])
    return log.with_meta(channel_map=None if channel_map is None else log.meta.channel_map)
