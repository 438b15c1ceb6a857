"""hydrolog.estimation.calibrate: the rig file's tolerances as the prior, rows counted at their autocorrelation."""

import dataclasses
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hydrolog.estimation.batch import residual_scale
from hydrolog.estimation.calibrate import calibrate
from hydrolog.io import read_log
from hydrolog.rig import load_rig
from hydrolog.sim.perturb import LAB_RIG_SEED, perturb_rig

sys.path.insert(0, str(Path(__file__).resolve().parent))
from synth import synth_log  # noqa: E402

SAMPLES = Path(__file__).resolve().parents[2] / "sample_logs"


def test_residual_scale_counts_white_rows_once_and_correlated_rows_at_their_autocorrelation():
    rng = np.random.default_rng(0)
    white = rng.normal(0.0, 2.0, (40000, 4))
    assert residual_scale(white, 50) == pytest.approx(4.0, rel=0.1)
    rho = 0.9  # AR(1): integrated autocorrelation time (1 + rho) / (1 - rho) = 19
    e = rng.normal(0.0, 1.0, (40000, 4))
    r = np.empty_like(e)
    r[0] = e[0]
    for k in range(1, len(e)):
        r[k] = rho * r[k - 1] + e[k]
    assert residual_scale(r, 400) == pytest.approx(r.var(0).mean() * 19.0, rel=0.2)


@settings(max_examples=20, deadline=None)
@given(st.floats(0.1, 10.0), st.integers(2, 40))
def test_residual_scale_is_never_below_the_plain_variance(scale, block):
    r = np.random.default_rng(block).normal(0.0, scale, (2000, 4))
    assert residual_scale(r, block) >= 0.999 * float(np.mean(r**2))


def test_the_lab_machine_is_found_within_its_files_tolerance():
    """The sample empty-arm log is the lab machine (rig seed LAB_RIG_SEED, link masses within 10 % of
    the file).  The log alone drives m_2, m_3, m_4 along the chain's nearly collinear gravity
    columns to 2.5, 5.2, 0.75 kg; with the file's tolerances as the prior they land on the machine."""
    rig = load_rig("lab4dof")
    true = perturb_rig(rig, LAB_RIG_SEED).rig
    out, rep = calibrate(read_log(SAMPLES / "p2p_empty.mcap"), rig)
    got = [j.link.mass for j in out.joints[1:]]
    np.testing.assert_allclose(got, [j.link.mass for j in true.joints[1:]], rtol=0.04)
    alone = [rep["log_alone"][f"m_{i}"] for i in (2, 3, 4)]
    assert max(abs(a / j.link.mass - 1) for a, j in zip(alone, true.joints[1:])) > 0.3  # what the prior is for
    assert not rep["at_bound"]
    # the interval of a mass the log cannot separate from its neighbours is the prior's, not a white-noise one
    for i in (2, 3, 4):
        assert rep["standard_error"][f"m_{i}"] == pytest.approx(rep["prior_sd"][f"m_{i}"], rel=0.5)
        assert rep["status"][f"m_{i}"] == "poorly_determined"
    assert rep["prior_sd"]["m_2"] == pytest.approx(0.1 * 5.0) and rep["prior_sd"]["off_1"] is None


def test_a_file_off_by_twice_its_tolerance_is_still_corrected_where_the_log_tells(rig):
    """Link masses 20 % above the file (two of its 10 % tolerances), a noisy synthetic log: the prior
    costs a little (within 5 %), it does not hold the file's values."""
    f = [1.0, 1.2, 1.2, 1.2]
    phys = dataclasses.replace(rig, joints=tuple(
        dataclasses.replace(j, link=dataclasses.replace(j.link, mass=j.link.mass * f[i])) for i, j in enumerate(rig.joints)))
    out, rep = calibrate(synth_log(phys, 0.0, duration=20, seed=21, noise=True), rig)
    np.testing.assert_allclose([j.link.mass for j in out.joints[1:]], [j.link.mass for j in phys.joints[1:]], rtol=0.05)
    assert all(rep["status"][f"m_{i}"] == "determined" for i in (2, 3, 4))
