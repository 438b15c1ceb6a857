"""The main-job check: one simulated log written in every format gives the same
``hydrolog estimate --json`` payload (to 1e-6 kg; CAN up to the DBC's scaling)."""

from __future__ import annotations

import json

import pytest
from click.testing import CliRunner

from hydrolog.cli.main import COMMANDS, cli
from hydrolog.io import read_log, write_log

from .conftest import WRITE_TARGETS, same_table

#: the CAN log quantises angles to 1e-6 rad and pressures to 1 Pa (recipes/dbc/lab4dof.dbc); on
#: 10 s of paper_p2p that moved the estimate by well under a gram; 5 g leaves room for other seeds
CAN_TOLERANCE_KG = 5e-3


@pytest.fixture(scope="module")
def sim_files(tmp_path_factory):
    from hydrolog.sim import load_scenario, simulate

    log = simulate(load_scenario("paper_p2p"), load_mass=5.0, duration=10.0, seed=3)
    d = tmp_path_factory.mktemp("formats")
    out = []
    for name, fmt, exact in WRITE_TARGETS:
        write_log(log, d / name, format=fmt)
        out.append((d / name, exact))
    return log, out


def _mass(path):
    res = CliRunner().invoke(cli, ["estimate", str(path), "--json"])
    assert res.exit_code == 0, res.output
    return json.loads(res.output)["mass_kg"]


def test_every_format_reads_back_the_simulated_table(sim_files):
    log, files = sim_files
    for path, exact in files:
        back = read_log(path)
        same_table(log, back, exact=exact, cols=list(log.frame.columns))


def test_every_format_gives_the_same_payload_estimate(sim_files):
    if "estimate" not in COMMANDS:
        pytest.skip("the estimate command is not registered in this tree")
    log, files = sim_files
    ref = _mass(files[0][0])
    assert 3.0 < ref < 7.0      # a payload estimate, not a failure value
    for path, exact in files[1:]:
        m = _mass(path)
        if exact:
            assert abs(m - ref) <= 1e-6, (path.name, m, ref)
        else:
            assert abs(m - ref) <= CAN_TOLERANCE_KG, (path.name, m, ref)
