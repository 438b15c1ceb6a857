"""`hydrolog batch`: rows per log, a bad log named with exit 1, -j 2 == Dask, TTY progress, atomic output."""

import json
import os
import pty
import select
import shutil
import signal
import subprocess
import sys

import pandas as pd
import pytest
from click.testing import CliRunner

from hydrolog.cli.main import cli


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    """Five short simulated logs (3 s each, different payloads and seeds) and one corrupt file."""
    from hydrolog.io import write_log
    from hydrolog.sim import load_scenario, simulate

    d = tmp_path_factory.mktemp("batch_logs")
    sc = load_scenario("paper_p2p")
    for k, m in enumerate([0.0, 1.0, 2.5, 4.0, 5.0]):
        write_log(simulate(sc, controller="pid", load_mass=m, duration=3.0, seed=10 + k), d / f"log{k}.csv")
    (d / "corrupt.csv").write_bytes(b"t,q1\n0.0,\x00\x01garbage\n")
    return d


def _batch(args):
    return CliRunner().invoke(cli, ["batch", *map(str, args)])


def test_batch_writes_a_row_per_good_log_names_the_bad_one_and_exits_1(logs, tmp_path):
    res = _batch([logs, "-o", tmp_path / "out", "-j", "2"])
    assert res.exit_code == 1, res.output
    assert "FAILED" in res.output and "corrupt.csv" in res.output
    assert "1 of 6 logs failed" in res.output and "corrupt.csv" in res.output.splitlines()[-1]
    frame = pd.read_csv(tmp_path / "out" / "summary.csv")
    assert len(frame) == 5 and sorted(frame["name"]) == [f"log{k}" for k in range(5)]
    data = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert data["n_failed"] == 1 and data["failures"][0]["path"].endswith("corrupt.csv")
    assert "\x1b" not in res.output and "\r" not in res.output  # not a terminal: plain lines


def test_batch_of_good_logs_exits_0_and_fail_if_exits_1_naming_the_rule(logs, tmp_path):
    good = [logs / f"log{k}.csv" for k in range(5)]
    res = _batch([*good, "-o", tmp_path / "ok"])
    assert res.exit_code == 0, res.output
    assert res.output.count("] ok ") == 5
    frame = pd.read_csv(tmp_path / "ok" / "summary.csv")
    worst = frame["max_error_deg"].max()
    res = _batch([*good, "-o", tmp_path / "ok2", "--fail-if", f"max_error_deg>{worst * 0.999:.6g}"])
    assert res.exit_code == 1 and "--fail-if triggered" in res.output and "max_error_deg>" in res.output
    res = _batch([*good, "-o", tmp_path / "ok3", "--fail-if", f"max_error_deg>{worst * 1.001:.6g}"])
    assert res.exit_code == 0, res.output


def test_bad_fail_if_is_a_usage_error(logs, tmp_path):
    res = _batch([logs, "-o", tmp_path, "--fail-if", "error_pct>+1"])
    assert res.exit_code == 2 and "compare" in res.output
    res = _batch([logs, "-o", tmp_path, "--fail-if", "nonsense"])
    assert res.exit_code == 2 and "KEY OP VALUE" in res.output


def test_dask_local_cluster_gives_the_same_summaries_as_two_processes(logs, tmp_path):
    distributed = pytest.importorskip("distributed", reason="the dask extra (hydrolog[dask]) is not installed")
    res = _batch([logs, "-o", tmp_path / "j2", "-j", "2"])
    assert res.exit_code == 1
    with distributed.LocalCluster(processes=False, n_workers=2, threads_per_worker=1,
                                  dashboard_address=None) as cluster:
        res_d = _batch([logs, "-o", tmp_path / "dask", "--dask", cluster.scheduler_address])
    assert res_d.exit_code == 1 and "corrupt.csv" in res_d.output
    assert (tmp_path / "j2" / "summary.csv").read_text() == (tmp_path / "dask" / "summary.csv").read_text()
    assert (tmp_path / "j2" / "summary.json").read_text() == (tmp_path / "dask" / "summary.json").read_text()


def test_dask_unreachable_scheduler_is_one_error(logs, tmp_path):
    pytest.importorskip("distributed", reason="the dask extra (hydrolog[dask]) is not installed")
    res = _batch([logs / "log0.csv", "-o", tmp_path, "--dask", "tcp://127.0.0.1:9",
                  "--dask-timeout", "1"])
    assert res.exit_code == 1 and "Error:" in res.output and "tcp://127.0.0.1:9" in res.output


def _cmd(*args):
    return [sys.executable, "-c", "import sys; from hydrolog.cli.main import main; sys.exit(main())", *map(str, args)]


def test_progress_bar_on_a_terminal(logs, tmp_path):
    master, slave = pty.openpty()
    proc = subprocess.Popen(_cmd("batch", logs / "log0.csv", logs / "log1.csv", "-o", tmp_path),
                            stdout=slave, stderr=slave, stdin=subprocess.DEVNULL)
    os.close(slave)
    out = b""
    while True:
        r, _, _ = select.select([master], [], [], 120)
        if not r:
            break
        try:
            chunk = os.read(master, 4096)
        except OSError:  # EIO once the child closed the terminal
            break
        if not chunk:
            break
        out += chunk
    os.close(master)
    assert proc.wait(60) == 0, out
    text = out.decode("utf-8", "replace")
    assert "\r" in text and "batch" in text and "2/2" in text  # a bar redrawn in place, with counts
    assert "] ok " not in text  # no per-log lines on a terminal


def test_a_batch_killed_half_way_leaves_the_old_summary(logs, tmp_path):
    src = tmp_path / "many"
    src.mkdir()
    for k in range(12):  # enough work that the kill lands long before the end
        shutil.copy(logs / f"log{k % 5}.csv", src / f"copy{k:02d}.csv")
        shutil.copy(logs / f"log{k % 5}.meta.json", src / f"copy{k:02d}.meta.json")
    out = tmp_path / "out"
    out.mkdir()
    (out / "summary.json").write_text('{"old": true}\n')
    (out / "summary.csv").write_text("old\n")
    proc = subprocess.Popen(_cmd("batch", src, "-o", out), stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    first = proc.stdout.readline()
    proc.send_signal(signal.SIGKILL)
    proc.wait(30)
    assert b"[1/12] ok" in first
    assert proc.returncode == -signal.SIGKILL
    assert (out / "summary.json").read_text() == '{"old": true}\n'
    assert (out / "summary.csv").read_text() == "old\n"


def test_a_killed_batch_resumes_where_it_stopped_and_gives_the_same_summary(logs, tmp_path):
    src = tmp_path / "many"
    src.mkdir()
    for k in range(8):
        shutil.copy(logs / f"log{k % 5}.csv", src / f"copy{k:02d}.csv")
        shutil.copy(logs / f"log{k % 5}.meta.json", src / f"copy{k:02d}.meta.json")
    out = tmp_path / "out"
    proc = subprocess.Popen(_cmd("batch", src, "-o", out), stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    done = [proc.stdout.readline() for _ in range(2)]  # a row is in the journal before its line
    proc.send_signal(signal.SIGKILL)
    proc.wait(30)
    assert all(b"] ok" in ln for ln in done), done
    journal = out / "summary.partial.jsonl"
    kept = journal.read_text().splitlines()
    assert len(kept) >= 3 and not (out / "summary.csv").exists()  # a header and at least two rows

    res = CliRunner().invoke(cli, ["batch", str(src), "-o", str(out)])
    assert res.exit_code == 0, res.output
    assert res.output.count("] resumed") == len(kept) - 1
    assert f"resumed {len(kept) - 1} rows from an interrupted run" in res.output
    assert not journal.exists()
    full = CliRunner().invoke(cli, ["batch", str(src), "-o", str(tmp_path / "full")])
    assert full.exit_code == 0 and "resumed" not in full.output
    for name in ("summary.csv", "summary.json"):
        assert (out / name).read_bytes() == (tmp_path / "full" / name).read_bytes(), name
