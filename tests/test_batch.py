"""Batch runner: input expansion, per-log failure capture, parallel == serial, atomic summaries."""

import io
import json

import pandas as pd
import pytest

from hydrolog.batch import BatchConfig, RunOptions, process_one, run_batch, write_batch
from hydrolog.errors import ConfigError, LogReadError


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    """Three short simulated logs (3 s, PID, different payloads and seeds) and one corrupt file."""
    from hydrolog.io import write_log
    from hydrolog.sim import load_scenario, simulate

    d = tmp_path_factory.mktemp("logs")
    sc = load_scenario("paper_p2p")
    for k, (m, seed) in enumerate([(0.0, 1), (2.5, 2), (5.0, 3)]):
        write_log(simulate(sc, controller="pid", load_mass=m, duration=3.0, seed=seed), d / f"run{k}.csv")
    (d / "bad.csv").write_text("this is,not\na log,at all\n")
    return d


def test_a_bad_log_is_captured_with_its_name_and_the_rest_go_on(logs):
    res = run_batch([logs], BatchConfig(jobs=1))
    assert len(res.items) == 4 and len(res.rows) == 3
    (bad,) = res.failures
    assert bad.path.endswith("bad.csv") and "bad.csv" in bad.error
    assert [r["name"] for r in res.rows] == ["run0", "run1", "run2"]
    for r in res.rows:
        assert r["mass_kg"] is not None and r["max_error_deg"] is not None and r["kind"] == "log"


def test_parallel_rows_equal_serial_rows_and_progress_sees_every_log(logs):
    seen = []
    serial = run_batch([logs], BatchConfig(jobs=1))
    par = run_batch([logs], BatchConfig(jobs=2), on_item=lambda it, done, total: seen.append((done, total)))
    assert par.to_dict() == serial.to_dict()
    assert sorted(seen) == [(1, 4), (2, 4), (3, 4), (4, 4)]


def test_process_one_never_raises(tmp_path):
    it = process_one(0, str(tmp_path / "gone.csv"), RunOptions())
    assert not it.ok and "gone.csv" in it.error
    it = process_one(0, str(tmp_path), RunOptions(rig="no_such_rig"))
    assert not it.ok and "no_such_rig" in it.error


def test_fail_if_on_rows(logs):
    res = run_batch([str(logs / "run*.csv")], BatchConfig(fail_if=("max_error_deg>0", "mass_kg>1000")))
    hit = res.triggered
    assert len(hit) == 3 and all(t.expr.text == "max_error_deg>0" for t in hit)
    assert {t.run for t in hit} == {"run0", "run1", "run2"}
    with pytest.raises(ConfigError, match="compare"):
        run_batch([logs], BatchConfig(fail_if=("error_pct>+1",)))
    with pytest.raises(ConfigError, match="unknown figure"):
        run_batch([logs], BatchConfig(fail_if=("speed>1",)))


def test_write_batch_rows_and_failures(logs, tmp_path):
    res = run_batch([logs], BatchConfig(jobs=2))
    csv, js = write_batch(res, tmp_path / "out")
    frame = pd.read_csv(csv)
    assert list(frame["name"]) == ["run0", "run1", "run2"]
    data = json.loads(js.read_text())
    assert data["n_inputs"] == 4 and data["n_ok"] == 3 and data["n_failed"] == 1
    assert data["failures"][0]["path"].endswith("bad.csv")
    assert [p.name for p in sorted((tmp_path / "out").iterdir())] == ["summary.csv", "summary.json"]
    from_json = pd.read_csv(io.StringIO(pd.DataFrame(data["rows"]).to_csv(index=False, float_format="%.17g")))
    pd.testing.assert_frame_equal(frame, from_json)


def test_an_interrupted_batch_resumes_with_a_journal(logs, tmp_path):
    from hydrolog.batch import Journal

    paths = [str(p) for p in sorted(logs.glob("run*.csv"))]
    seen = []

    def interrupted(i, path, options):
        if len(seen) == 2:
            raise KeyboardInterrupt
        seen.append(path)
        return process_one(i, path, options)

    jpath = tmp_path / "summary.partial.jsonl"
    j = Journal(jpath, RunOptions())
    with pytest.raises(KeyboardInterrupt):
        run_batch(paths, BatchConfig(), worker=interrupted, journal=j)
    j.close(finished=False)
    with open(jpath, "a") as fh:  # the line being written when the power went
        fh.write('{"path": "cut sh')

    again = []

    def counting(i, path, options):
        again.append(path)
        return process_one(i, path, options)

    j = Journal(jpath, RunOptions())
    resumed = run_batch(paths, BatchConfig(), worker=counting, journal=j)
    assert again == paths[2:]
    assert [it.resumed for it in resumed.items] == [True, True, False]
    assert resumed.rows == run_batch(paths, BatchConfig()).rows
    j.close(finished=True)
    assert not jpath.exists()


def test_a_journal_of_other_options_or_a_changed_log_is_not_reused(logs, tmp_path):
    import shutil

    from hydrolog.batch import Journal

    src = tmp_path / "run0.csv"
    shutil.copy(logs / "run0.csv", src)
    shutil.copy(logs / "run0.meta.json", tmp_path / "run0.meta.json")
    jpath = tmp_path / "j.jsonl"
    j = Journal(jpath, RunOptions())
    run_batch([src], BatchConfig(), journal=j)
    j.close(finished=False)
    assert Journal(jpath, RunOptions()).done(str(src)) is not None
    assert Journal(jpath, RunOptions(controller="pid")).done(str(src)) is None
    assert Journal(jpath, RunOptions(), restart=True).done(str(src)) is None
    with open(src, "a") as fh:
        fh.write("\n")
    assert Journal(jpath, RunOptions()).done(str(src)) is None
