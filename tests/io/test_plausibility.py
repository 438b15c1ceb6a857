"""hydrolog.io.plausibility: logs that are not what the rig file describes, caught before estimating.

Every case runs on two files of different formats (CSV and MCAP), made from the sample logs
of two different runs (5 kg and the empty arm), through the readers as a user's file would be.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hydrolog.io import read_log, write_log
from hydrolog.io.inspect import inspect_log
from hydrolog.io.plausibility import (STUCK_FALSE_ALARM, check_log, joint_reach, max_joint_rate,
                                     repeat_probability, stuck_run_length)

REPO = Path(__file__).resolve().parents[2]
SOURCES = [("p2p_5kg.csv", ".csv"), ("p2p_empty.mcap", ".mcap")]


@pytest.fixture(scope="module")
def originals():
    return {name: read_log(REPO / "sample_logs" / name) for name, _ in SOURCES}


def _variant(log, change):
    """The log with its frame changed by ``change(frame)`` and without the truth column."""
    fr = log.frame.drop(columns=["m_true"]).copy()
    change(fr)
    return dataclasses.replace(log, frame=fr)


def _written(tmp_path, log, suffix, change):
    p = tmp_path / f"variant{suffix}"
    write_log(_variant(log, change), p)
    return read_log(p)


def _cols(fr, prefix):
    return [c for c in fr.columns if c.startswith(prefix) and c[len(prefix):].isdigit()]


def _bar(fr):
    for c in _cols(fr, "pa") + _cols(fr, "pb") + ["ps"]:
        fr[c] = fr[c] / 1e5


def _deg(fr):
    for c in _cols(fr, "q") + _cols(fr, "qref"):
        fr[c] = np.degrees(fr[c])


def _ms(fr):
    fr["t"] = fr["t"] * 1000.0


def _noise(fr):
    rng = np.random.default_rng(3)
    for c in fr.columns:
        if c != "t":
            fr[c] = rng.standard_normal(len(fr))


@pytest.mark.parametrize("name,suffix", SOURCES)
@pytest.mark.parametrize("change,check,needle", [
    (_bar, "pressure", 'unit = "bar"'),
    (_deg, "angle", 'unit = "deg"'),
    (_ms, "time", 'unit = "ms"'),
    (_noise, None, None),
])
def test_wrong_units_and_noise_are_unusable(tmp_path, originals, rig, name, suffix, change, check, needle):
    log = _written(tmp_path, originals[name], suffix, change)
    p = check_log(log, rig)
    assert p.verdict == "unusable" and p.bad.all()
    if needle:
        hit = [f for f in p.findings if f.check == check and f.level == "unusable"]
        assert hit and needle in hit[0].message, [f.message for f in p.findings]
    else:  # noise: angles move faster than the rig can and the pressures are off scale
        assert {"rate", "pressure"} <= {f.check for f in p.findings if f.level == "unusable"}


@pytest.mark.parametrize("name,suffix", SOURCES)
def test_the_sample_logs_are_plausible(originals, rig, name, suffix):
    p = check_log(originals[name], rig)
    assert p.verdict == "ok" and not p.findings and not p.bad.any()


@pytest.mark.parametrize("name,suffix", SOURCES)
def test_time_going_back_is_a_break_not_an_interleaving(tmp_path, originals, rig, name, suffix):
    def back(fr):
        k = len(fr) // 2
        fr.loc[k:, "t"] = fr.loc[k:, "t"] - 10.0

    src = originals[name]
    log = _written(tmp_path, src, suffix, back)
    assert np.all(np.diff(log.t) > 0)
    assert len(log) == len(src) - 400  # the 10 s (400 samples) that repeat times already seen
    p = check_log(log, rig)
    assert p.verdict == "doubtful"
    (f,) = [f for f in p.findings if f.check == "time"]
    assert "time went back 9.975 s" in f.message and "no load change" in f.message


def test_inspect_gives_the_same_findings(tmp_path, originals, rig):
    p = tmp_path / "bar.csv"
    write_log(_variant(originals["p2p_5kg.csv"], _bar), p)
    res = inspect_log(p, rig=rig)
    assert res.verdict == "unusable"
    assert [f.message for f in res.plausibility.findings] == [f.message for f in check_log(read_log(p), rig).findings]
    d = res.to_dict()
    assert d["findings"][0]["level"] == "unusable" and d["readable"] and not d["usable"]


def test_a_few_bad_samples_are_left_out_not_the_log(originals, rig):
    fr = originals["p2p_5kg.csv"].frame.copy()
    fr.loc[100:104, "pa2"] = 5e7  # beyond the 250 bar sensors
    fr.loc[300, "q3"] = 2.5  # beyond the elbow's reach
    p = check_log(dataclasses.replace(originals["p2p_5kg.csv"], frame=fr), rig)
    assert p.verdict == "doubtful" and int(p.bad.sum()) >= 6 and p.bad[100:105].all() and p.bad[300]


def test_bounds_come_from_the_rig_file(rig):
    reach = joint_reach(rig)
    for (lo, hi), j in zip(reach, rig.joints):
        assert lo < j.q_min and hi > j.q_max
    faster = dataclasses.replace(rig, hydraulics=dataclasses.replace(rig.hydraulics, pump_flow=2 * rig.hydraulics.pump_flow))
    assert np.all(max_joint_rate(faster) >= max_joint_rate(rig)) and np.any(max_joint_rate(faster) > max_joint_rate(rig))


def test_random_numbers_scaled_to_the_rig_are_not_ok(originals, rig):
    """Noise inside every range of the rig file: the angles move faster than the rig can, and
    with the angles kept, random pressures leave a torque the model cannot explain."""
    from hydrolog.estimation import estimate_log

    log = originals["p2p_5kg.csv"]
    rng = np.random.default_rng(11)
    fr = log.frame.drop(columns=["m_true"]).copy()
    n = len(fr)
    for c in _cols(fr, "pa") + _cols(fr, "pb"):
        fr[c] = rng.uniform(rig.hydraulics.tank_pressure, rig.hydraulics.supply_pressure, n)
    kept_angles = dataclasses.replace(log, frame=fr.copy())
    for i, j in enumerate(rig.joints, 1):
        fr[f"q{i}"] = rng.uniform(j.q_min, j.q_max, n)
    random_angles = dataclasses.replace(log, frame=fr)
    assert check_log(random_angles, rig).verdict == "unusable"
    res = estimate_log(kept_angles, rig)
    assert res.stats["verdict"] != "ok" and not res.stats["model_fit"]["fits"]


def _stuck(fr):
    fr["pa2"] = fr["pa2"].iloc[len(fr) // 3]


@pytest.mark.parametrize("name,suffix", SOURCES)
def test_a_stuck_pressure_sensor_is_unusable(tmp_path, originals, rig, name, suffix):
    log = _written(tmp_path, originals[name], suffix, _stuck)
    p = check_log(log, rig)
    assert p.verdict == "unusable" and p.bad.all() and "pa2" in p.implausible
    (f,) = [f for f in p.findings if f.check == "stuck"]
    assert f.channels == ("pa2",) and "stuck sensor" in f.message and "joint j2" in f.message


def test_a_stuck_stretch_is_left_out(originals, rig):
    """The pressure holds for 5 s of a move: those samples only are left out."""
    log = originals["p2p_5kg.csv"]
    fr = log.frame.copy()
    q2 = fr["q2"].to_numpy()
    sweep = 0.05 * (rig.joints[1].q_max - rig.joints[1].q_min)
    a = next(k for k in range(len(fr) - 200) if np.ptp(q2[k:k + 200]) > 2 * sweep)
    fr.loc[a:a + 199, "pb2"] = fr.loc[a, "pb2"]
    p = check_log(dataclasses.replace(log, frame=fr), rig)
    assert p.verdict == "doubtful"
    assert p.bad[a:a + 200].all() and int(p.bad.sum()) == 200
    (f,) = [f for f in p.findings if f.check == "stuck"]
    assert f.channels == ("pb2",) and "left out" in f.message


def test_repeats_at_rest_or_below_the_resolution_are_not_stuck(originals, rig):
    log = originals["p2p_5kg.csv"]
    fr = log.frame.copy()
    fr["q2"] = fr["q2"].iloc[0]  # the joint does not move: a held pressure proves nothing
    fr["pa2"] = fr["pa2"].iloc[0]
    assert not [f for f in check_log(dataclasses.replace(log, frame=fr), rig).findings if f.check == "stuck"]
    quiet = dataclasses.replace(rig, sensors=dataclasses.replace(rig.sensors, pressure_noise=1.0))
    fr = log.frame.copy()
    _stuck(fr)  # noise far below the 381 Pa step: repeats are natural, the check is not made
    p = check_log(dataclasses.replace(log, frame=fr), quiet)
    assert p.bounds["stuck_run_samples"] is None and not [f for f in p.findings if f.check == "stuck"]


@settings(max_examples=20, deadline=None)
@given(ratio=st.floats(0.05, 5.0))
def test_repeat_probability_is_what_noisy_readings_show(ratio):
    """Against quantized noisy readings of values of random phase (200 000 pairs)."""
    rng = np.random.default_rng(int(ratio * 1e6))
    lsb, sigma, n = 1.0, ratio, 200_000
    x = rng.uniform(0, 1000, n)
    r1 = np.round(x + sigma * rng.standard_normal(n))
    r2 = np.round(x + sigma * rng.standard_normal(n))
    seen = float(np.mean(r1 == r2))
    p = repeat_probability(sigma, lsb)
    assert abs(seen - p) < 4 * np.sqrt(p * (1 - p) / n) + 1e-4
    k = stuck_run_length(p, 10_000)
    if k is not None:  # n (1 - p) p^(k-1) runs of k or more: at most the alarm rate, k - 1 not
        assert 10_000 * (1 - p) * p ** (k - 1) <= STUCK_FALSE_ALARM * (1 + 1e-9)
        assert k == 2 or 10_000 * (1 - p) * p ** (k - 2) > STUCK_FALSE_ALARM
