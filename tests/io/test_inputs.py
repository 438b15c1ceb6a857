"""Input expansion: files, folders and globs to log paths; what is no log is skipped and said."""

import pytest

from hydrolog.errors import LogReadError
from hydrolog.io.inputs import expand_inputs


@pytest.fixture
def logs(tmp_path):
    """Three CSV logs with their metadata sidecars and one corrupt CSV (expansion reads no file)."""
    d = tmp_path / "logs"
    d.mkdir()
    for k in range(3):
        (d / f"run{k}.csv").write_text("t,q1\n0,0\n")
        (d / f"run{k}.meta.json").write_text("{}")
    (d / "bad.csv").write_text("this is,not\na log,at all\n")
    return d


def test_expand_inputs_files_folders_globs(logs, tmp_path):
    good = sorted(logs.glob("run*.csv"))
    assert expand_inputs([logs]) == sorted(logs.glob("*.csv"))  # folder: no .meta.json sidecars
    assert expand_inputs([str(logs / "run*.csv")]) == good
    # duplicates are dropped, first occurrence wins; an explicit file is kept whatever it is
    assert expand_inputs([good[1], str(logs / "run*.csv")]) == [good[1], good[0], good[2]]
    # what a shell's dir/* names besides logs (sidecars, scripts) is skipped, and said
    (tmp_path / "remake.sh").write_text("x")
    skipped = []
    got = expand_inputs([*sorted(logs.iterdir()), tmp_path / "remake.sh"], skipped=skipped)
    assert got == sorted(logs.glob("*.csv"))  # bad.csv kept: it has a log suffix
    assert sorted(p.split("/")[-1] for p, _ in skipped) == ["remake.sh", "run0.meta.json", "run1.meta.json",
                                                             "run2.meta.json"]
    with pytest.raises(LogReadError, match="no log files among the inputs"):
        expand_inputs([tmp_path / "remake.sh"])
    with pytest.raises(LogReadError, match="no such file or folder"):
        expand_inputs([tmp_path / "missing.csv"])
    with pytest.raises(LogReadError, match="no log files"):
        expand_inputs([str(tmp_path / "*.mcap")])
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(LogReadError, match="no log files"):
        expand_inputs([empty])
