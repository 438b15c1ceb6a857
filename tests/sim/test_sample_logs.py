"""sample_logs/: small, remade by sample_logs/remake.sh, and still what the simulator makes."""

import shlex
from pathlib import Path

import numpy as np
import pandas as pd
from click.testing import CliRunner

from hydrolog.cli.main import cli
from hydrolog.io import read_log

SAMPLES = Path(__file__).resolve().parents[2] / "sample_logs"
SCRIPT = SAMPLES / "remake.sh"


def _commands():
    """name -> hydrolog argument list, from the script's `hydrolog simulate ...` lines."""
    out = {}
    for line in SCRIPT.read_text().splitlines():
        if line.startswith("hydrolog "):
            args = shlex.split(line)[1:]
            out[Path(args[args.index("-o") + 1]).name] = args
    return out


def test_every_sample_log_exists_and_all_are_small():
    names = _commands()
    assert {"p2p_empty.mcap", "p2p_5kg.csv", "load_steps.mcap"} <= set(names)
    for name in names:
        assert (SAMPLES / name).is_file(), name
    total = sum(p.stat().st_size for p in SAMPLES.iterdir() if p.is_file())
    assert total < 2e6


def test_regenerating_the_5kg_log_gives_the_same_table(tmp_path):
    args = _commands()["p2p_5kg.csv"]
    args[args.index("-o") + 1] = str(tmp_path / "p2p_5kg.csv")
    res = CliRunner().invoke(cli, args)
    assert res.exit_code == 0, res.output
    new, old = read_log(tmp_path / "p2p_5kg.csv"), read_log(SAMPLES / "p2p_5kg.csv")
    pd.testing.assert_frame_equal(new.frame, old.frame, check_exact=True)
    assert new.meta.extra["seed"] == old.meta.extra["seed"]


def test_sample_logs_carry_their_ground_truth():
    empty = read_log(SAMPLES / "p2p_empty.mcap")
    np.testing.assert_array_equal(empty.frame["m_true"], 0.0)
    five = read_log(SAMPLES / "p2p_5kg.csv")
    np.testing.assert_array_equal(five.frame["m_true"], 5.0)
    steps = read_log(SAMPLES / "load_steps.mcap")
    m = steps.frame["m_true"].to_numpy()
    np.testing.assert_array_equal(np.unique(m), [0.0, 2.5, 5.0, 7.5])
    # every change falls while the reference stands still
    change = np.nonzero(np.diff(m))[0] + 1
    qref = steps.block("qref")
    for k in change:
        assert np.all(qref[k - 4:k + 4] == qref[k]), steps.t[k]
