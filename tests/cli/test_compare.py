"""`hydrolog compare`: two runs that differ only in the seed, deltas, --fail-if on both sides."""

import json

import pytest
from click.testing import CliRunner

from hydrolog.cli.main import cli


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Two 4 s runs of the same scenario and payload; only the noise seed differs."""
    from hydrolog.io import write_log
    from hydrolog.sim import load_scenario, simulate

    d = tmp_path_factory.mktemp("compare")
    sc = load_scenario("paper_p2p")
    for seed in (1, 2):
        write_log(simulate(sc, controller="pid", load_mass=2.5, duration=4.0, seed=seed), d / f"seed{seed}.csv")
    return d / "seed1.csv", d / "seed2.csv"


def _compare(*args):
    return CliRunner().invoke(cli, ["compare", *map(str, args)])


@pytest.fixture(scope="module")
def deltas(runs):
    res = _compare(*runs, "--json")
    assert res.exit_code == 0, res.output
    return json.loads(res.output)


def test_compare_prints_every_figure_with_its_change(runs, deltas):
    figs = deltas["comparisons"][0]["figures"]
    for key in ("mass_kg", "error_pct", "max_error_deg", "rmse_deg_j2", "cart_max_error_cm"):
        f = figs[key]
        assert f["delta"] == pytest.approx(f["b"] - f["a"])
    assert any(f["delta"] not in (0, None) for f in figs.values())  # the seed changes something
    res = _compare(*runs)
    assert res.exit_code == 0
    assert "seed1" in res.output and "seed2" in res.output and "B - A" in res.output
    line = next(ln for ln in res.output.splitlines() if ln.startswith("error_pct "))
    assert f"{figs['error_pct']['delta']:+.4g}" in line


def test_fail_if_on_the_delta_triggers_exactly_when_exceeded(runs, deltas):
    d = deltas["comparisons"][0]["figures"]["error_pct"]["delta"]
    a, b = (runs if d >= 0 else runs[::-1])  # order the runs so the change is >= 0
    d = abs(d)
    assert d > 0, "two noise seeds gave the same error: nothing to threshold"
    below, above = f"error_pct>+{d * 0.99 - 1e-9:.9f}", f"error_pct>+{d * 1.01 + 1e-9:.9f}"
    res = _compare(a, b, "--fail-if", below)
    assert res.exit_code == 1, res.output
    assert "FAIL" in res.output and "--fail-if triggered" in res.output and below in res.output
    res = _compare(a, b, "--fail-if", above)
    assert res.exit_code == 0, res.output
    assert "ok    " + above in res.output


def test_compare_summaries_from_report_and_batch(runs, tmp_path):
    r = CliRunner().invoke(cli, ["batch", *map(str, runs), "-o", str(tmp_path / "b1")])
    assert r.exit_code == 0, r.output
    res = _compare(tmp_path / "b1" / "summary.json", runs[1], "--json")
    assert res.exit_code == 0, res.output
    comps = json.loads(res.output)["comparisons"]
    assert len(comps) == 1  # seed2 named on both sides: paired by name
    assert all(f["delta"] in (0, None) for f in comps[0]["figures"].values())


def test_bad_fail_if_and_bad_summary(runs, tmp_path):
    res = _compare(*runs, "--fail-if", "error_pct>>1")
    assert res.exit_code == 2 and "KEY OP VALUE" in res.output
    bad = tmp_path / "summary.json"
    bad.write_text("[1, 2]")
    res = _compare(bad, runs[0])
    assert res.exit_code == 1 and res.output.startswith("Error:") and "summary.json" in res.output


@pytest.mark.parametrize("b_error,expect", [(4.01, 1), (3.99, 0), (3.0, 0), (1.0, 0)])
def test_literal_error_pct_plus_1_on_summaries(tmp_path, b_error, expect):
    """'error_pct>+1' with A at 3 %: exit 1 exactly when B's error is above 4 %."""
    for name, e in (("a", 3.0), ("b", b_error)):
        (tmp_path / f"{name}.json").write_text(json.dumps({"rows": [{"name": "run", "error_pct": e,
                                                                       "mass_kg": 5.0}]}))
    res = _compare(tmp_path / "a.json", tmp_path / "b.json", "--fail-if", "error_pct>+1")
    assert res.exit_code == expect, res.output
    assert ("--fail-if triggered: error_pct>+1" in res.output) == bool(expect)
