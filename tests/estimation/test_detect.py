"""Eq. 37-38 detection: the plain step against the class; delay and refractory behaviour."""

import numpy as np
import pytest

from hydrolog.estimation.detect import DetectorState, LoadChangeDetector, detect_step

KW = dict(tau=0.3, threshold_kg=1.2, threshold_rel=0.2, hold=0.15, refractory=3.0)


def test_class_equals_plain_function():
    rng = np.random.default_rng(0)
    dm = np.concatenate([rng.normal(0, 0.3, 400), 2.5 + rng.normal(0, 0.3, 80), rng.normal(0, 0.3, 400)])
    det = LoadChangeDetector(**KW)
    st = DetectorState()
    a = [det.step(x, 0.025, 1.0) for x in dm]
    b = [detect_step(st, x, 0.025, 1.0, **KW) for x in dm]
    assert a == b
    assert sum(a) == 1


def test_a_step_is_detected_within_half_a_second_and_noise_is_not():
    det = LoadChangeDetector(**KW)
    fired = [det.step(0.0, 0.025, 0.0) for _ in range(200)]  # 5 s quiet
    assert not any(fired)
    for k in range(80):
        if det.step(2.5, 0.025, 0.0):
            break
    assert (k + 1) * 0.025 <= 0.5


def test_refractory_blocks_a_second_event():
    det = LoadChangeDetector(**KW)
    [det.step(0.0, 0.025, 0.0) for _ in range(200)]
    events = [det.step(3.0, 0.025, 0.0) for _ in range(100)]  # 2.5 s above, right after an event
    assert sum(events) == 1


def test_relative_threshold_scales_with_the_estimate():
    st = DetectorState(quiet=10.0)
    hits = [detect_step(st, 1.5, 0.025, 10.0, **KW) for _ in range(200)]  # thr 2 kg at 10 kg
    assert not any(hits)
    with pytest.raises(TypeError):
        detect_step(st, 1.5, 0.025, 10.0)  # the settings are keyword-only and required
