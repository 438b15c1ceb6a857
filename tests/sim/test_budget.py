"""A simulation whose log would not fit in memory is refused before it starts (sim/budget.py)."""

import pytest

from hydrolog.errors import ConfigError
from hydrolog.sim import simulate
from hydrolog.sim.budget import BYTES_PER_SAMPLE, check_fits


def test_a_run_that_fits_gives_its_sample_count():
    assert check_fits(10.0, 0.025, available=10**9) == 401


def test_a_run_over_half_the_memory_is_refused_with_the_limit_stated():
    avail = 1000 * BYTES_PER_SAMPLE
    assert check_fits(499 * 0.025, 0.025, available=avail) == 500
    with pytest.raises(ConfigError, match=r"--duration 12\.5 s is 501 samples .* the longest run that fits is about 12 s"):
        check_fits(500 * 0.025, 0.025, available=avail)


@pytest.mark.parametrize("bad", [float("inf"), float("nan"), 0.0, -1.0])
def test_durations_that_are_no_duration_are_refused(bad):
    with pytest.raises(ConfigError, match="finite duration > 0"):
        check_fits(bad, 0.025, available=10**9)


def test_the_library_refuses_too_before_allocating():
    with pytest.raises(ConfigError, match="the limit is"):
        simulate("paper_p2p", duration=1e9)
    with pytest.raises(ConfigError, match="finite duration"):
        simulate("paper_p2p", duration=float("inf"))



def test_a_live_record_is_checked_against_the_disk_not_the_memory(tmp_path):
    from hydrolog.sim.budget import LOG_PER_SPILL, check_disk

    row = 240
    free = int(1001 * row * (1 + LOG_PER_SPILL))
    assert check_disk(1000 * 0.025, 0.025, row, tmp_path, free=free) == 1001
    with pytest.raises(ConfigError, match=r"--duration 25\.025 s is 1002 samples .* about 842 kB, .* 841 kB free"):
        check_disk(1001 * 0.025, 0.025, row, tmp_path, free=free)
    assert check_disk(1001 * 0.025, 0.025, row, tmp_path, free=free, with_log=False) == 1002  # the spill alone
    # a shift of 8 h needs no memory, only 0.3 GB of spill and about 0.7 GB of log
    assert check_disk(8 * 3600, 0.025, row, tmp_path, free=10**9) == 1152001


def test_live_refuses_a_duration_whose_record_does_not_fit_on_disk_before_it_opens_the_bus(tmp_path):
    from click.testing import CliRunner

    from hydrolog.cli.main import cli

    res = CliRunner().invoke(cli, ["live", "--can", "--interface", "no-such-interface", "--duration", "3e7",
                                   "-o", str(tmp_path / "x.csv")])
    assert res.exit_code == 1 and "its record on disk" in res.stderr and "free" in res.stderr, res.output
    assert not list(tmp_path.iterdir())
