"""The watchdog on explicit times (no wall clock in these tests)."""

import pytest

from hydrolog.live.watchdog import Watchdog, overrun, silence_expired


def test_silence_rule_boundary():
    assert not silence_expired(1.0, 1.1, 0.1 + 1e-12)
    assert silence_expired(1.0, 1.1000001, 0.1)


def test_overrun_rule():
    assert not overrun(0.025, 0.025)
    assert overrun(0.0251, 0.025)
    assert not overrun(0.04, 0.025, factor=2.0)


def test_watchdog_trips_after_its_periods_and_feeding_rearms_it():
    wd = Watchdog(period=0.025, periods=4)
    assert not wd.expired(123.0)  # not armed yet
    wd.start(10.0)
    assert not wd.expired(10.099)
    assert wd.expired(10.101)
    wd.feed(10.1)
    assert not wd.expired(10.19)
    assert "4 periods (100 ms)" in wd.reason()


def test_receive_never_blocks_past_the_deadline_nor_half_a_period():
    wd = Watchdog(period=0.025, periods=4)
    wd.start(0.0)
    assert wd.wait_budget(0.0) == pytest.approx(0.0125 + 1e-4)
    assert wd.wait_budget(0.095) == pytest.approx(0.005 + 1e-4)
    assert wd.wait_budget(0.2) == pytest.approx(1e-4)


def test_lockstep_timeout_is_in_seconds():
    wd = Watchdog(period=0.025, periods=4, timeout=1.5)
    wd.start(0.0)
    wd.feed(0.0)
    assert not wd.expired(1.4) and wd.expired(1.6)
    assert "1.5 s (lock-step)" in wd.reason()


def test_startup_wait_applies_until_the_first_sample_only():
    wd = Watchdog(period=0.025, periods=4, startup=5.0)
    wd.start(0.0)
    assert not wd.expired(4.9) and wd.expired(5.1)
    assert wd.reason() == "watchdog: no complete sensor sample within 5 s of the start"
    wd.feed(5.0)
    assert not wd.expired(5.09) and wd.expired(5.11)  # from now on: 4 periods
    assert Watchdog(period=0.025, periods=4, timeout=1.0, startup=0.1).startup == 1.0  # never below timeout
