"""Synthetic canonical logs for the reader / writer tests (no simulator needed)."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from hydrolog.io import Log, LogMeta

#: (suffix or folder name, write_log format, exact float64 round trip)
WRITE_TARGETS = [
    ("log.csv", None, True),
    ("log.mcap", None, True),
    ("log.bag", None, True),
    ("log_ros2_mcap", None, True),
    ("log_ros2_sqlite3", "ros2-sqlite3", True),
    ("log.mat", None, True),
    ("log.log", None, False),     # candump: the DBC's scaling
    ("log.asc", None, False),
    ("log.blf", None, False),
    ("log.trc", None, False),
]


def make_log(n: int = 200, seed: int = 0, extra: bool = True, nan_at: int | None = 7,
             dt: float = 0.025, start_time: float | None = 1.7e9) -> Log:
    """A log with every canonical column, random but plausible, one NaN dropout in q2."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) * dt
    d = {"t": t}
    mid = {3: -0.9}  # inside each joint's reach on lab4dof (the elbow folds downwards)
    for i in range(1, 5):
        d[f"q{i}"] = mid.get(i, 0.0) + 0.5 * np.sin(0.7 * i * t) + rng.normal(0, 1e-3, n)
    for p, mean in (("pa", 5e6), ("pb", 3e6)):
        for i in range(1, 5):
            d[f"{p}{i}"] = mean + rng.normal(0, 2e5, n)
    d["ps"] = 8e6 + rng.normal(0, 1e4, n)
    for i in range(1, 5):
        d[f"u{i}"] = rng.uniform(-10, 10, n)
    for i in range(1, 5):
        d[f"qref{i}"] = mid.get(i, 0.0) + 0.5 * np.sin(0.7 * i * t)
    d["m_true"] = np.where(t < t[n // 2], 0.0, 2.5)
    if extra:
        d["m_hat"] = rng.normal(2.0, 0.5, n)
        d["theta_m_t"] = rng.normal(2.0, 0.5, n)
    if nan_at is not None:
        d["q2"][nan_at] = np.nan
    meta = LogMeta(start_time=start_time, rig="lab4dof", sample_period=dt,
                   extra={"kind": "trace", "events": [{"t": 1.0, "kind": "load_change"}]})
    return Log(pd.DataFrame(d), meta)


def can_tolerance() -> dict[str, float]:
    """Half an LSB of every signal of recipes/dbc/lab4dof.dbc (read from the DBC itself)."""
    import cantools

    from hydrolog.io.channelmap import DBC_DIR

    db = cantools.database.load_file(str(DBC_DIR / "lab4dof.dbc"))
    return {s.name: 0.5 * s.scale * (1 + 1e-9) + 1e-12 for m in db.messages for s in m.signals}


def same_table(a: Log, b: Log, exact: bool = True, cols=None) -> None:
    """Assert ``b`` holds ``a``'s columns (or ``cols``) with the same values (NaN where NaN);
    not exact: within the DBC's half LSB, and t within the CAN formats' 1 us stamp resolution."""
    cols = list(a.frame.columns) if cols is None else cols
    assert list(b.frame.columns) == cols
    tol = can_tolerance() if not exact else {}
    for c in cols:
        x, y = a.frame[c].to_numpy(float), b.frame[c].to_numpy(float)
        if exact:
            np.testing.assert_array_equal(y, x, err_msg=c)
        else:
            # t: the first and each stamp rounded to 1 us (candump, asc, trc print 6 decimals
            # of absolute epoch seconds), plus float64's 0.24 us spacing near 2e9 s
            np.testing.assert_allclose(y, x, err_msg=c, rtol=0, atol=tol.get(c, 1.6e-6 if c == "t" else 0))


@pytest.fixture
def small_log():
    return make_log()
