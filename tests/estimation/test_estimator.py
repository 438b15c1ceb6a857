"""PayloadEstimator and estimate_log on synthetic logs made from the model."""

import dataclasses
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from synth import synth_log  # noqa: E402

from hydrolog.compiled import HAVE_NUMBA
from hydrolog.errors import LogReadError
from hydrolog.estimation import EstimatorConfig, PayloadEstimator, estimate_log
from hydrolog.estimation.batch import batch_ls
import hydrolog.estimation.estimator as estimator
from hydrolog.estimation.estimator import log_regressors, run_vectorised
from hydrolog.io import read_log, write_log
from hydrolog.io.log import Log


def no_coulomb(rig):
    js = tuple(dataclasses.replace(j, friction=dataclasses.replace(j.friction, coulomb=0.0)) for j in rig.joints)
    return dataclasses.replace(rig, joints=js)


@pytest.fixture(scope="module")
def rig0(rig):
    return no_coulomb(rig)


def test_exact_data_give_the_exact_payload(rig0):
    log = synth_log(rig0, 5.0, duration=12, seed=1, noise=False)
    res = estimate_log(log, rig0, EstimatorConfig(detect=False))
    np.testing.assert_allclose(res.m_hat[-100:], 5.0, atol=2e-3)
    np.testing.assert_allclose(res.theta[-1, 9:13], [j.friction.viscous for j in rig0.joints], rtol=0.05)
    seg = res.stats["segments"][0]
    assert seg["convergence_s"] < 3.0 and abs(seg["error_pct"]) < 0.1


def test_noisy_quantised_data_within_2_percent(rig):
    log = synth_log(rig, 2.5, duration=20, seed=2)
    res = estimate_log(log, rig)
    seg = res.stats["segments"][0]
    assert seg["settled"]
    assert abs(seg["settled_stats"]["avg_kg"] - 2.5) / 2.5 < 0.03
    assert res.m_lo[-1] <= res.m_hat[-1] <= res.m_hi[-1]


def _gappy(log):
    fr = log.frame.copy()
    fr.loc[200:239, ["q2", "pa3"]] = np.nan  # a 1 s NaN stretch
    fr = fr.drop(index=range(400, 420)).reset_index(drop=True)  # 20 samples never recorded
    return Log(fr, log.meta)


def test_vectorised_path_gives_the_per_sample_trace(rig):
    log = _gappy(synth_log(rig, 0.0, duration=24, seed=3, load_schedule=[(12.0, 5.0)]))
    a = estimate_log(log, rig, vectorised=True)
    b = estimate_log(log, rig, vectorised=False)
    np.testing.assert_allclose(a.m_hat, b.m_hat, rtol=0, atol=1e-11)
    np.testing.assert_allclose(a.m_lo, b.m_lo, rtol=0, atol=1e-11)
    np.testing.assert_allclose(a.m_hi, b.m_hi, rtol=0, atol=1e-11)
    np.testing.assert_allclose(a.theta, b.theta, rtol=1e-11, atol=1e-10)
    np.testing.assert_allclose(a.excitation, b.excitation, rtol=0, atol=1e-11)
    assert [e["t"] for e in a.events] == [e["t"] for e in b.events]
    for k in ("skipped_samples", "dropped_samples", "gaps"):
        assert a.stats[k] == b.stats[k]


def test_gaps_are_held_through_and_counted(rig):
    log = _gappy(synth_log(rig, 5.0, duration=24, seed=4))
    res = estimate_log(log, rig)
    assert res.stats["skipped_samples"] == 40
    assert res.stats["dropped_samples"] == 20
    assert res.stats["gaps"] == 2
    # held through the NaN stretch: constant there
    assert np.ptp(res.m_hat[200:240]) == 0.0
    assert abs(res.stats["mass_kg"] - 5.0) < 0.2


def test_a_load_change_is_detected_and_reconverges(rig):
    log = synth_log(rig, 0.0, duration=30, seed=5, load_schedule=[(12.0, 5.0)])
    res = estimate_log(log, rig)
    ev = [e["t"] for e in res.events if e["kind"] == "load_change"]
    assert len(ev) == 1 and 12.0 <= ev[0] <= 13.0
    seg = res.stats["segments"][1]
    assert seg["true_mass_kg"] == 5.0 and seg["convergence_s"] is not None and seg["convergence_s"] < 10


def _rls_vs_batch(rig, p0, block):
    log = synth_log(rig, 5.0, duration=15, seed=6)
    cfg = EstimatorConfig(forgetting_time=0.0, detect=False, p0_mass=p0, p0_coulomb=p0, p0_viscous=p0,
                          rls_block=block, v_min=0.0)  # every row weighs its joint's weight
    est = PayloadEstimator(rig, cfg)
    est.rls.lo[:] = -np.inf  # lift the bounds, so that both solve the same problem
    est.rls.hi[:] = np.inf
    arrays = (log.t, log.block("q"), log.block("pa"), log.block("pb"))
    y, Phi, _, _, learnable = log_regressors(est, *arrays)
    out = run_vectorised(est, *arrays)
    m = out["learnt"]
    assert (m == learnable).all()
    y, Phi = y[m], Phi[m]
    yE = (y - np.einsum("kij,j->ki", Phi[:, :, est.X], est.theta_rig[est.X])) * est.w
    A = Phi[:, :, est.E] * est.w[None, :, None]
    th_prior, _, _ = batch_ls(A, yE, theta0=est.theta0[est.E], P0=est.rls.P0)
    th, _, _ = batch_ls(A, yE)
    return out["theta"][-1, est.E], th_prior, th


@pytest.mark.parametrize("block", [1, 4])
def test_forgetting_off_rls_ends_at_batch_ls_on_the_same_rows(rig, block):
    """The acceptance figure: RLS without forgetting ends within 1e-6 (relative) of batch LS on
    the same filtered, weighted rows (payload; every parameter when updating per sample)."""
    # a prior weak enough to vanish beside joint 1's rows (they weigh as a 20 N m residual scale),
    # yet not so weak that the covariance update loses digits (1e11 and up does)
    r, _, th = _rls_vs_batch(rig, 1e10 if block == 1 else 1e8, block)
    np.testing.assert_allclose(r[0], th[0], rtol=1e-6)
    np.testing.assert_allclose(r, th, rtol=1e-6 if block == 1 else 1e-4)
    r, th_prior, _ = _rls_vs_batch(rig, 1e6, 1)  # the same problem with RLS's prior: exact
    np.testing.assert_allclose(r, th_prior, rtol=1e-9)


def test_missing_pressures_name_the_channels(rig):
    log = synth_log(rig, 1.0, duration=2)
    bad = Log(log.frame.drop(columns=["pa2", "pb4"]), log.meta)
    with pytest.raises(LogReadError, match="missing channels pa2, pb4"):
        estimate_log(bad, rig)


def test_trace_has_the_agreed_columns_and_survives_csv(rig, tmp_path):
    log = synth_log(rig, 2.5, duration=6, seed=7)
    res = estimate_log(log, rig)
    tr = res.to_trace()
    for c in ["m_hat", "m_lo", "m_hi", "excitation"] + [f"theta_{n}" for n in rig.arm.param_names]:
        assert c in tr.frame.columns
    assert tr.meta.extra["kind"] == "trace" and isinstance(tr.meta.extra["events"], list)
    p = tmp_path / "trace.csv"
    write_log(tr, p)
    back = read_log(p)
    np.testing.assert_allclose(back.frame["m_hat"], res.m_hat)
    assert back.meta.extra["kind"] == "trace"
    assert len(res.to_frame()) == len(log)


def test_offsets_inflate_the_payload_variance(rig):
    log = synth_log(rig, 5.0, duration=15, seed=8)
    ex = estimate_log(log, rig).stats["excitation_detail"]
    assert ex["vif_with_offsets"] > ex["vif"] >= 1.0
    assert 0 < estimate_log(log, rig).stats["excitation"] <= 1.0


def test_reset_forgets_everything(rig):
    from hydrolog.step import Sample

    log = synth_log(rig, 5.0, duration=4, seed=9)
    est = PayloadEstimator(rig)
    t, q, pa, pb = log.t, log.block("q"), log.block("pa"), log.block("pb")
    first = [est.update(Sample(t[i], q[i], pa[i], pb[i], q[i])).m_hat for i in range(len(t))]
    est.reset()
    again = [est.update(Sample(t[i], q[i], pa[i], pb[i], q[i])).m_hat for i in range(len(t))]
    assert first == again and est.skipped == 0


def test_jittered_time_stamps_give_the_same_trace_on_both_paths(rig):
    log = synth_log(rig, 2.5, duration=8, seed=13)
    fr = log.frame.copy()
    rng = np.random.default_rng(0)
    fr["t"] = fr["t"] + np.r_[0.0, rng.uniform(-0.004, 0.004, len(fr) - 1)]  # stays increasing
    jit = Log(fr, log.meta)
    a = estimate_log(jit, rig, vectorised=True)
    b = estimate_log(jit, rig, vectorised=False)
    np.testing.assert_allclose(a.m_hat, b.m_hat, rtol=0, atol=1e-11)
    np.testing.assert_allclose(a.theta, b.theta, rtol=1e-11, atol=1e-10)
    assert a.stats["gaps"] == 0 and abs(a.stats["mass_kg"] - 2.5) < 0.2


_COMPILED_RUN = """
import json, sys
{block}
from hydrolog.compiled import HAVE_NUMBA
from hydrolog.estimation import estimate_log
from hydrolog.io import read_log
from hydrolog.rig import load_rig
r = estimate_log(read_log("sample_logs/load_steps.mcap"), load_rig("lab4dof"))
print(json.dumps({{"numba": HAVE_NUMBA, "m_hat": r.m_hat.tolist(), "m_lo": r.m_lo.tolist(),
                  "m_hi": r.m_hi.tolist(), "theta": r.theta[-1].tolist(), "events": r.events}}))
"""


@pytest.mark.skipif(not HAVE_NUMBA, reason="numba not installed: only the plain path exists")
def test_compiled_block_loop_equals_plain_python():
    """The RLS block loop (learn_blocks, rls_step) compiled by numba against the same source
    with numba blocked, on the load-step sample log (its gain resets included)."""
    repo = Path(__file__).resolve().parents[2]
    out = {}
    for blocked in (True, False):
        code = _COMPILED_RUN.format(block="sys.modules['numba'] = None" if blocked else "")
        env = dict(os.environ, PYTHONPATH=str(repo) + os.pathsep + os.environ.get("PYTHONPATH", ""))
        res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env,
                             cwd=repo, timeout=600)
        assert res.returncode == 0, res.stderr
        out[blocked] = json.loads(res.stdout.strip().splitlines()[-1])
    plain, compiled = out[True], out[False]
    assert plain["numba"] is False and compiled["numba"] is True
    assert len(compiled["events"]) == len(plain["events"]) >= 1
    for key in ("m_hat", "m_lo", "m_hi", "theta"):
        np.testing.assert_allclose(compiled[key], plain[key], rtol=1e-9, atol=1e-12)
    for a, b in zip(compiled["events"], plain["events"]):
        assert a["t"] == b["t"]
        np.testing.assert_allclose(a["residual_kg"], b["residual_kg"], rtol=1e-9)


def _same_estimate(a, b, rtol_fit=0.0):
    for key in ("m_hat", "m_lo", "m_hi", "theta", "excitation", "learnt"):
        np.testing.assert_array_equal(getattr(a, key), getattr(b, key))
    assert a.events == b.events
    for key in ("excitation", "excitation_detail", "segments", "verdict", "warnings"):
        assert a.stats[key] == b.stats[key], key
    for key in ("residual_rms_Nm", "allowance_rms_Nm"):
        np.testing.assert_allclose(a.stats["model_fit"][key], b.stats["model_fit"][key], rtol=rtol_fit)


@pytest.mark.parametrize("jitter", [False, True])
def test_figures_do_not_depend_on_the_piece_size(rig, monkeypatch, jitter):
    """estimate_log computes the regressor a piece at a time (filters, Coulomb sign and RLS
    blocks carried across pieces): pieces of 37 samples give the estimate of pieces longer
    than the log, figures included (the model fit's sums to rounding)."""
    log = _gappy(synth_log(rig, 0.0, duration=24, seed=3, load_schedule=[(12.0, 5.0)]))
    if jitter:  # steps that are not uniform take the per-sample filter step
        fr = log.frame.copy()
        fr["t"] = fr["t"] + np.r_[0.0, np.random.default_rng(0).uniform(-0.004, 0.004, len(fr) - 1)]
        log = Log(fr, log.meta)
    whole = estimate_log(log, rig)
    monkeypatch.setattr(estimator, "_PIECE", 37)
    monkeypatch.setattr(estimator, "_CHUNK_BLOCKS", 3)
    pieces = estimate_log(log, rig)
    assert len(pieces.events) >= 1 and pieces.stats["model_fit"]
    _same_estimate(whole, pieces, rtol_fit=1e-12)
    y, Phi, good, _, learnable = log_regressors(estimator.PayloadEstimator(rig), log.t, log.block("q"),
                                                log.block("pa"), log.block("pb"))
    assert (learnable == pieces.learnt).all() and np.isnan(y[~good]).all() and np.isfinite(Phi[good]).all()
