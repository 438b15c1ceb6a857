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

