"""The public API of hydrolog/__init__.py: light to import, thin over the library, and the README's
notebook example runs as written."""

import dataclasses
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import hydrolog

REPO = Path(__file__).resolve().parents[1]
SAMPLES = REPO / "sample_logs"


def test_import_hydrolog_is_light_and_lists_the_api():
    code = ("import sys, hydrolog\n"
            "heavy = [m for m in ('numpy', 'pandas', 'scipy', 'matplotlib', 'mcap', 'rosbags', 'can', 'click')"
            " if m in sys.modules]\nprint('HEAVY', heavy)\nprint(sorted(hydrolog.__all__))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         cwd=REPO).stdout
    assert "HEAVY []" in out
    for name in ("read_log", "write_log", "load_rig", "estimate", "calibrate", "simulate", "replay",
                 "EstimateResult", "__version__"):
        assert name in hydrolog.__all__ and name in dir(hydrolog)
    assert re.fullmatch(r"\d+\.\d+.*", hydrolog.__version__)
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        hydrolog.nope  # noqa: B018


def test_estimate_on_a_sample_log():
    r = hydrolog.estimate(hydrolog.read_log(SAMPLES / "p2p_5kg.csv"), hydrolog.load_rig("lab4dof"))
    assert isinstance(r, hydrolog.EstimateResult) and dataclasses.is_dataclass(r)
    with pytest.raises(dataclasses.FrozenInstanceError):
        r.events = []
    lo, hi = r.ci95_kg
    assert lo <= r.mass_kg <= hi
    assert abs(r.mass_kg - 5.0) < 0.5          # the log's m_true is 5 kg
    assert r.mass_kg == r.stats["mass_kg"] and r.segments == r.stats["segments"]
    assert r.verdict == r.stats["verdict"] and r.warnings == r.stats["warnings"]
    assert tuple(r.to_dict()["ci95_kg"]) == r.ci95_kg
    fr = r.to_frame()
    assert {"t", "m_hat", "m_lo", "m_hi", "excitation"} <= set(fr.columns)
    np.testing.assert_allclose(fr["m_hat"].iloc[-1], r.mass_kg)
    # the same object the CLI renders: a path and a recipe name work as well as objects
    again = hydrolog.estimate(SAMPLES / "p2p_5kg.csv", "lab4dof", "default")
    assert again.mass_kg == r.mass_kg


def test_write_simulate_replay_calibrate(tmp_path):
    log = hydrolog.simulate("paper_p2p", load_mass=0.0, duration=4.0, seed=1)
    assert isinstance(log, hydrolog.Log) and log.duration == pytest.approx(4.0, abs=0.05)
    p = hydrolog.write_log(log, tmp_path / "sim.csv")
    back = hydrolog.read_log(p)
    np.testing.assert_allclose(back.frame["q1"], log.frame["q1"])
    rep = hydrolog.replay(back, "pid")
    assert isinstance(rep, hydrolog.ReplayResult) and rep.ucmd.shape == (len(back), 4)
    short = hydrolog.Log(back.frame.iloc[:20].reset_index(drop=True), back.meta)
    with pytest.raises(hydrolog.HydrologError, match="usable samples"):
        hydrolog.calibrate(short, "lab4dof")


def test_calibrate_on_the_empty_arm_sample():
    c = hydrolog.calibrate(SAMPLES / "p2p_empty.mcap")
    assert isinstance(c, hydrolog.CalibrationResult)
    assert len(c.residual_rms_Nm) == 4 and set(c.identified) == set(c.report["nominal"])
    assert "[[joints]]" in c.to_toml("calibrated")


def _readme_notebook_block() -> str:
    text = (REPO / "README.md").read_text()
    m = re.search(r"## From a notebook\n.*?```python\n(.*?)```", text, re.S)
    assert m, "README.md lost its '## From a notebook' python block"
    return m.group(1)


def test_readme_notebook_example_runs_as_written(tmp_path, monkeypatch):
    import matplotlib

    matplotlib.use("Agg")
    code = _readme_notebook_block()
    assert len(code.strip().splitlines()) <= 12
    for rel in re.findall(r'"(sample_logs/[^"]+)"', code):
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(REPO / rel, tmp_path / rel)
    monkeypatch.chdir(tmp_path)
    exec(compile(code, "README.md", "exec"), {})
    assert list(tmp_path.glob("*.png"))
