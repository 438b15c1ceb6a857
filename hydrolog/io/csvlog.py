"""hydrolog's own CSV: the canonical table as it stands, metadata in ``<name>.meta.json``."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pandas as pd

from hydrolog.errors import LogReadError, LogWriteError
from hydrolog.io.log import Log, LogMeta, canonical_order


def meta_path(path: Path) -> Path:
    path = Path(path)
    return path.with_name(path.stem + ".meta.json")


def write_csv_log(log: Log, path) -> None:
    path = Path(path)
    frame = log.frame[canonical_order(log.frame.columns)]
    tmp = path.with_name(f".{path.name}.tmp")
    tmp_meta = path.with_name(f".{meta_path(path).name}.tmp")
    try:
        frame.to_csv(tmp, index=False, float_format="%.17g")
        tmp_meta.write_text(json.dumps(log.meta.to_dict(), indent=2, default=str))
        os.replace(tmp, path)
        os.replace(tmp_meta, meta_path(path))
    except OSError as err:
        tmp.unlink(missing_ok=True)
        tmp_meta.unlink(missing_ok=True)
        raise LogWriteError(f"{path}: {err}") from err


def read_csv_log(path, channel_map=None) -> Log:
    path = Path(path)
    try:
        frame = pd.read_csv(path)
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError, ValueError) as err:
        raise LogReadError(f"{path}: not a readable CSV log: {err}") from err
    except OSError as err:
        raise LogReadError(f"{path}: {err}") from err
    bad = [c for c in frame.columns if not np.issubdtype(frame[c].dtype, np.number)]
    if bad:
        raise LogReadError(f"{path}: non-numeric columns {', '.join(map(str, bad))}")
    meta = LogMeta(source=str(path), format="csv")
    mp = meta_path(path)
    if mp.exists():
        try:
            meta = LogMeta.from_dict({**json.loads(mp.read_text()), "source": str(path), "format": "csv"})
        except (json.JSONDecodeError, TypeError) as err:
            raise LogReadError(f"{mp}: bad metadata sidecar: {err}") from err
    return Log(frame.astype(float), meta).validate()
