"""Summary rows, comparison of two rows, and the --fail-if expressions."""

import math

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings, strategies as st

from hydrolog.errors import ConfigError
from hydrolog.metrics import summary as S


def _estimate(mass=5.1, errs=(2.0, -4.0), conv=(3.0, 6.5)):
    segs = [{"t_start_s": 10.0 * k, "t_end_s": 10.0 * (k + 1), "mass_kg": mass, "ci95_kg": [mass - .1, mass + .1],
             "convergence_s": c, "true_mass_kg": 5.0, "error_pct": e} for k, (e, c) in enumerate(zip(errs, conv))]
    return {"mass_kg": mass, "ci95_kg": [mass - 0.2, mass + 0.3], "converged_at_s": 3.0, "segments": segs,
            "events": [{"t": 10.2, "kind": "load_change"}], "excitation": 0.8, "samples_per_s": 12345.0}


def _tracking(scale=1.0):
    return pd.DataFrame({"joint": [1, 2, 3, 4], "max_error_deg": scale * np.array([0.1, 0.5, 0.3, 0.2]),
                         "rmse_deg": scale * np.array([0.05, 0.2, 0.1, 0.1]),
                         "iae_deg_s": scale * np.array([1.0, 2.0, 3.0, 0.5])})


def test_row_takes_worst_segment_and_worst_joint():
    s = S.make_summary("run", "run.csv", estimate=_estimate(), tracking=_tracking(),
                       cartesian={"max_error_cm": 0.8, "rmse_cm": 0.3}, extra={"duration_s": 20.0})
    row = s.row()
    assert row["error_pct"] == -4.0 and row["abs_error_pct"] == 4.0  # -4 is the worst segment, signed
    assert row["convergence_s"] == 6.5
    assert row["max_error_deg"] == 0.5 and row["max_error_deg_j3"] == 0.3 and row["iae_deg_s"] == 3.0
    assert row["ci95_lo_kg"] == pytest.approx(4.9) and row["ci95_hi_kg"] == pytest.approx(5.4)
    assert row["n_segments"] == 2 and row["n_events"] == 1 and row["unsettled_segments"] == 0
    assert row["cart_max_error_cm"] == 0.8 and row["duration_s"] == 20.0
    assert "samples_per_s" not in row  # timing stays out of the row
    assert list(s.to_frame().columns) == list(row)


def test_unsettled_segment_makes_convergence_never_and_is_counted():
    row = S.make_summary("r", estimate=_estimate(errs=(2.0, None), conv=(3.0, None))).row()
    assert row["convergence_s"] is None and row["unsettled_segments"] == 1
    assert row["error_pct"] == 2.0
    trig = S.check_row([S.parse_fail_if("convergence_s>10")], row)
    assert trig[0].triggered and "never" in trig[0].detail


def test_row_without_estimate_or_tracking_has_every_key_as_none():
    row = S.make_summary("r").row()
    for k in S.BASE_KEYS:
        assert k in row
    assert row["mass_kg"] is None and row["max_error_deg"] is None


@pytest.mark.parametrize("text,key,op,value,delta,rel", [
    ("error_pct>5", "error_pct", ">", 5.0, False, False),
    ("convergence_s >= 10", "convergence_s", ">=", 10.0, False, False),
    ("max_error_deg>0.7", "max_error_deg", ">", 0.7, False, False),
    ("error_pct>+1", "error_pct", ">", 1.0, True, False),
    ("rmse_deg<-0.25", "rmse_deg", "<", -0.25, True, False),
    ("rmse_deg>+10%", "rmse_deg", ">", 10.0, True, True),
    ("mass_kg<=1e-1", "mass_kg", "<=", 0.1, False, False),
])
def test_parse_fail_if(text, key, op, value, delta, rel):
    e = S.parse_fail_if(text, S.known_keys())
    assert (e.key, e.op, e.delta, e.relative) == (key, op, delta, rel)
    assert e.value == pytest.approx(value)


@pytest.mark.parametrize("text,match", [
    ("error_pct", "expected KEY OP VALUE"), ("error_pct=>5", "expected KEY OP VALUE"),
    ("error_pct>5%", "signed value"), ("bogus>1", "unknown figure 'bogus'"), ("", "expected")])
def test_bad_fail_if_is_refused_with_a_reason(text, match):
    with pytest.raises(ConfigError, match=match):
        S.parse_fail_if(text, S.known_keys())


def test_check_row_triggers_exactly_above_threshold():
    row = S.make_summary("r", estimate=_estimate(), tracking=_tracking()).row()
    (t,) = S.check_row([S.parse_fail_if("max_error_deg>0.5")], row)
    assert not t.triggered and t.observed == 0.5
    (t,) = S.check_row([S.parse_fail_if("max_error_deg>=0.5")], row)
    assert t.triggered and "max_error_deg = 0.5 for r" in t.detail


def test_check_row_on_missing_figure_does_not_trigger_but_says_so():
    (t,) = S.check_row([S.parse_fail_if("error_pct>5")], S.make_summary("r").row())
    assert not t.triggered and t.observed is None and "not available" in t.detail


def test_check_row_refuses_delta_thresholds():
    with pytest.raises(ConfigError, match="compare"):
        S.check_row([S.parse_fail_if("error_pct>+1")], S.make_summary("r").row())


def test_compare_rows_gives_every_figure_and_its_change():
    a = S.make_summary("a", estimate=_estimate(errs=(2.0, 1.0)), tracking=_tracking()).row()
    b = S.make_summary("b", estimate=_estimate(errs=(2.0, 3.5)), tracking=_tracking(2.0)).row()
    comp = S.compare_rows(a, b, "a", "b")
    fr = comp.to_frame().set_index("figure")
    assert fr.loc["error_pct", "delta"] == pytest.approx(1.5)
    assert fr.loc["max_error_deg", "delta_pct"] == pytest.approx(100.0)
    assert "name" not in fr.index and "source" not in fr.index
    assert pd.isna(fr.loc["cart_max_error_cm", "delta"])  # missing in both
    d = comp.to_dict()
    assert d["figures"]["error_pct"]["b"] == 3.5


@settings(max_examples=60, deadline=None)
@given(a=st.floats(0, 50), b=st.floats(0, 50), thr=st.floats(-20, 20))
def test_delta_threshold_triggers_exactly_when_change_exceeds_it(a, b, thr):
    comp = S.compare_rows({"error_pct": a}, {"error_pct": b})
    text = f"error_pct>{'+' if thr >= 0 else '-'}{abs(thr)!r}"
    (t,) = S.check_comparison([S.parse_fail_if(text)], comp)
    assert t.triggered == ((b - a) > float(repr(thr)) if thr >= 0 else (b - a) > -abs(thr))


def test_relative_and_absolute_thresholds_in_compare():
    comp = S.compare_rows({"rmse_deg": 0.2}, {"rmse_deg": 0.23})
    (t,) = S.check_comparison([S.parse_fail_if("rmse_deg>+10%")], comp)
    assert t.triggered and t.observed == pytest.approx(15.0)
    (t,) = S.check_comparison([S.parse_fail_if("rmse_deg>+20%")], comp)
    assert not t.triggered
    (t,) = S.check_comparison([S.parse_fail_if("rmse_deg>0.22")], comp)  # unsigned: on run B
    assert t.triggered and t.observed == pytest.approx(0.23)


def test_compare_convergence_that_stops_converging_is_an_infinite_increase():
    comp = S.compare_rows({"convergence_s": 4.0, "n_segments": 1}, {"convergence_s": None, "n_segments": 1})
    (t,) = S.check_comparison([S.parse_fail_if("convergence_s>+5")], comp)
    assert t.triggered and math.isinf(t.observed)
    comp = S.compare_rows({"convergence_s": None, "n_segments": 0}, {"convergence_s": None, "n_segments": 0})
    (t,) = S.check_comparison([S.parse_fail_if("convergence_s>+5")], comp)
    assert not t.triggered and t.observed is None  # nothing estimated: not "never converged"


def test_settled_average_error_is_the_worst_segment():
    est = _estimate()
    est["segments"][0]["settled_stats"] = {"error_avg_pct": 1.5}
    est["segments"][1]["settled_stats"] = {"error_avg_pct": 2.5}
    assert S.make_summary("r", estimate=est).row()["error_avg_pct"] == 2.5


def test_without_truth_convergence_is_on_every_segment_and_no_truth_means_no_error():
    est = _estimate()
    for s in est["segments"]:
        del s["true_mass_kg"], s["error_pct"]
    row = S.make_summary("r", estimate=est).row()
    assert row["convergence_s"] == 6.5 and row["error_pct"] is None and row["true_mass_kg"] is None


@settings(max_examples=80, deadline=None)
@given(key=st.sampled_from(S.known_keys()), op=st.sampled_from([">", ">=", "<", "<="]),
       value=st.floats(0, 1e6, allow_nan=False), sign=st.sampled_from(["", "+", "-"]),
       pct=st.booleans(), space=st.sampled_from(["", " "]))
def test_parse_fail_if_reads_back_what_was_written(key, op, value, sign, pct, space):
    text = f"{key}{space}{op}{space}{sign}{value!r}{'%' if pct and sign else ''}"
    e = S.parse_fail_if(text, S.known_keys())
    assert (e.key, e.op, e.delta, e.relative) == (key, op, bool(sign), bool(pct and sign))
    assert e.value == (-value if sign == "-" else value)


def test_the_verdict_is_a_row_figure_that_fail_if_tests():
    est = {**_estimate(), "verdict": "doubtful", "warnings": ["one", "two"]}
    row = S.make_summary("r", estimate=est).row()
    assert row["verdict"] == "doubtful" and row["n_warnings"] == 2
    ne, eq = S.parse_fail_if("verdict!=ok"), S.parse_fail_if("verdict == doubtful")
    assert [t.triggered for t in S.check_row([ne, eq], row)] == [True, True]
    ok_row = S.make_summary("r", estimate={**est, "verdict": "ok", "warnings": []}).row()
    assert [t.triggered for t in S.check_row([ne, eq], ok_row)] == [False, False]
    with pytest.raises(ConfigError, match="text figure"):
        S.parse_fail_if("verdict!=fine")
    with pytest.raises(ConfigError, match="text figure"):
        S.parse_fail_if("mass_kg==ok")


def test_error_pct_is_signed_and_abs_error_pct_its_size():
    row = S.make_summary("r", estimate=_estimate(errs=(2.0, -4.0))).row()
    assert row["error_pct"] == -4.0 and row["abs_error_pct"] == 4.0
