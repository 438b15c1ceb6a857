"""Every command with hostile flags and files: exit 1 or 2, one ``Error:`` line (or click's usage
error), never a traceback, and no input touched (docs/cli.md)."""

import hashlib
import os
import shutil
from pathlib import Path

import pytest
from click.testing import CliRunner

from hydrolog.cli.main import cli

ROOT_DIR = Path(__file__).resolve().parents[2]
SAMPLES = ROOT_DIR / "sample_logs"
ROOT = hasattr(os, "geteuid") and os.geteuid() == 0


@pytest.fixture(scope="module")
def env(tmp_path_factory):
    """A short log with its sidecar, a ROS 2 bag folder, junk files, a file to put paths under,
    and a read-only folder (which root may still write: see the cases)."""
    from hydrolog.io import read_log, write_log

    d = tmp_path_factory.mktemp("hostile")
    log = read_log(SAMPLES / "p2p_5kg.csv")
    short = type(log)(log.frame.iloc[:200].reset_index(drop=True), log.meta)
    write_log(short, d / "log.csv")
    write_log(short, d / "bag")
    (d / "junk.csv").write_bytes(b"\x00\x01\x02 not a log\n")
    (d / "junk.mcap").write_bytes(os.urandom(256))
    (d / "empty.csv").write_text("")
    (d / "junk.toml").write_text("this is [not toml\n")
    shutil.copy(ROOT_DIR / "recipes" / "rigs" / "lab4dof.toml", d / "rig.toml")
    shutil.copy(ROOT_DIR / "recipes" / "scenarios" / "paper_p2p.toml", d / "scenario.toml")
    (d / "afile").write_text("a file, not a folder")
    (d / "folder").mkdir()
    ro = d / "readonly"
    ro.mkdir()
    ro.chmod(0o500)
    yield d
    ro.chmod(0o700)


def _cases():
    L, BAG = "{d}/log.csv", "{d}/bag"
    UNDER = "{d}/afile/out.csv"  # a path under a file: unwritable for root too
    cases = {
        # simulate: durations, seeds, payloads, outputs
        "simulate duration inf": ["simulate", "paper_p2p", "--duration", "inf", "-o", "{d}/o.csv"],
        "simulate duration nan": ["simulate", "paper_p2p", "--duration", "nan", "-o", "{d}/o.csv"],
        "simulate duration 1e300": ["simulate", "paper_p2p", "--duration", "1e300", "-o", "{d}/o.csv"],
        "simulate duration 1e7 (memory)": ["simulate", "paper_p2p", "--duration", "1e7", "-o", "{d}/o.csv"],
        "simulate duration -1": ["simulate", "paper_p2p", "--duration", "-1", "-o", "{d}/o.csv"],
        "simulate duration 0": ["simulate", "paper_p2p", "--duration", "0", "-o", "{d}/o.csv"],
        "simulate seed -1": ["simulate", "paper_p2p", "--seed", "-1", "-o", "{d}/o.csv"],
        "simulate rig-seed -1": ["simulate", "paper_p2p", "--rig-seed", "-1", "-o", "{d}/o.csv"],
        "simulate seed 1.5": ["simulate", "paper_p2p", "--seed", "1.5", "-o", "{d}/o.csv"],
        "simulate load-mass 1e6": ["simulate", "paper_p2p", "--load-mass", "1e6", "-o", "{d}/o.csv"],
        "simulate load-mass -1": ["simulate", "paper_p2p", "--load-mass", "-1", "-o", "{d}/o.csv"],
        "simulate load-mass nan": ["simulate", "paper_p2p", "--load-mass", "nan", "-o", "{d}/o.csv"],
        "simulate load-mass inf": ["simulate", "paper_p2p", "--load-mass", "inf", "-o", "{d}/o.csv"],
        "simulate schedule 1e6": ["simulate", "paper_p2p", "--load-schedule", "0:0,1:1e6", "-o", "{d}/o.csv"],
        "simulate schedule nan": ["simulate", "paper_p2p", "--load-schedule", "0:nan", "-o", "{d}/o.csv"],
        "simulate schedule inf time": ["simulate", "paper_p2p", "--load-schedule", "0:0,inf:1", "-o", "{d}/o.csv"],
        "simulate -o under a file": ["simulate", "paper_p2p", "--duration", "1", "-o", UNDER],
        "simulate -o missing folder": ["simulate", "paper_p2p", "--duration", "1", "-o", "{d}/nope/o.csv"],
        "simulate -o a folder": ["simulate", "paper_p2p", "--duration", "1", "-o", "{d}/folder"],
        "simulate -o read-only folder": ["simulate", "paper_p2p", "--duration", "1", "-o", "{d}/readonly/o.csv"],
        "simulate -o the scenario": ["simulate", "{d}/scenario.toml", "--duration", "1", "-o", "{d}/scenario.toml"],
        "simulate -o the rig": ["simulate", "paper_p2p", "--duration", "1", "--rig", "{d}/rig.toml",
                                      "-o", "{d}/rig.toml"],
        "simulate scenario junk": ["simulate", "{d}/junk.toml", "-o", "{d}/o.csv"],
        "simulate scenario folder": ["simulate", "{d}/folder", "-o", "{d}/o.csv"],
        "simulate rig missing": ["simulate", "paper_p2p", "--rig", "{d}/nope.toml", "-o", "{d}/o.csv"],
        "simulate rig junk": ["simulate", "paper_p2p", "--rig", "{d}/junk.toml", "-o", "{d}/o.csv"],
        "simulate rig folder": ["simulate", "paper_p2p", "--rig", "{d}/folder", "-o", "{d}/o.csv"],
        "simulate controller bad": ["simulate", "paper_p2p", "--controller", "lqr", "-o", "{d}/o.csv"],
        # estimate / inspect / replay / calibrate: files
        "estimate missing": ["estimate", "{d}/nope.csv"],
        "estimate folder": ["estimate", "{d}/folder"],
        "estimate junk csv": ["estimate", "{d}/junk.csv"],
        "estimate junk mcap": ["estimate", "{d}/junk.mcap"],
        "estimate empty": ["estimate", "{d}/empty.csv"],
        "estimate -o itself": ["estimate", L, "-o", L],
        "estimate -o in bag": ["estimate", BAG, "-o", BAG + "/trace.csv"],
        "estimate -o under a file": ["estimate", L, "-o", UNDER],
        "estimate -o the rig": ["estimate", L, "--rig", "{d}/rig.toml", "-o", "{d}/rig.toml"],
        "estimate map missing": ["estimate", L, "--map", "{d}/nope.toml"],
        "estimate map junk": ["estimate", L, "--map", "{d}/junk.toml"],
        "estimate config junk": ["estimate", L, "--config", "{d}/junk.toml"],
        "estimate rig junk": ["estimate", L, "--rig", "{d}/junk.toml"],
        "inspect missing": ["inspect", "{d}/nope.mcap"],
        "inspect folder": ["inspect", "{d}/folder"],
        "inspect junk mcap": ["inspect", "{d}/junk.mcap", "--json"],
        "inspect map junk": ["inspect", L, "--map", "{d}/junk.toml"],
        "replay -o itself": ["replay", L, "-o", L],
        "replay -o bag": ["replay", BAG, "-o", BAG],
        "replay missing": ["replay", "{d}/nope.csv"],
        "replay junk": ["replay", "{d}/junk.csv"],
        "calibrate -o itself": ["calibrate", L, "-o", L],
        "calibrate -o sidecar": ["calibrate", L, "-o", "{d}/log.meta.json"],
        "calibrate -o under a file": ["calibrate", L, "-o", "{d}/afile/rig.toml"],
        "calibrate -o the rig": ["calibrate", L, "--rig", "{d}/rig.toml", "-o", "{d}/rig.toml"],
        "calibrate missing": ["calibrate", "{d}/nope.csv", "-o", "{d}/rig.toml"],
        # convert
        "convert -o itself": ["convert", L, "-o", L],
        "convert -o the bag": ["convert", BAG, "-o", BAG],
        "convert -o inside the bag": ["convert", BAG, "-o", BAG + "/x.csv"],
        "convert -o replaces the bag holding the input": ["convert", BAG + "/bag.mcap", "-o", BAG],
        "convert -o read-only folder": ["convert", L, "-o", "{d}/readonly/x.mcap"],
        "convert -o under a file": ["convert", L, "-o", "{d}/afile/x.mcap"],
        "convert -o over a folder": ["convert", L, "-o", "{d}/folder"],
        "convert unknown suffix": ["convert", L, "-o", "{d}/x.xyz"],
        "convert missing": ["convert", "{d}/nope.csv", "-o", "{d}/x.mcap"],
        "convert junk": ["convert", "{d}/junk.mcap", "-o", "{d}/x.csv"],
        # report / batch / compare / study: folders
        "report missing": ["report", "{d}/nope.csv", "-o", "{d}/rep"],
        "report -o a file": ["report", L, "-o", "{d}/afile"],
        "report -o under a file": ["report", L, "-o", "{d}/afile/rep"],
        "report -o inside the bag": ["report", BAG, "-o", BAG + "/rep"],
        "report -o read-only": ["report", L, "-o", "{d}/readonly/rep"],
        "batch missing": ["batch", "{d}/nope.csv", "-o", "{d}/b"],
        "batch -o a file": ["batch", L, "-o", "{d}/afile"],
        "batch -o under a file": ["batch", L, "-o", "{d}/afile/b"],
        "batch -j 0": ["batch", L, "-o", "{d}/b", "-j", "0"],
        "batch -j -1": ["batch", L, "-o", "{d}/b", "-j", "-1"],
        "batch dask-timeout inf": ["batch", L, "-o", "{d}/b", "--dask-timeout", "inf"],
        "batch fail-if junk": ["batch", L, "-o", "{d}/b", "--fail-if", "mass_kg>>"],
        "compare missing a": ["compare", "{d}/nope.csv", L],
        "compare missing b": ["compare", L, "{d}/nope.csv"],
        "compare junk": ["compare", "{d}/junk.csv", L],
        "study missing": ["study", "{d}/nope.toml", "-o", "{d}/s"],
        "study junk": ["study", "{d}/junk.toml", "-o", "{d}/s"],
        "study -o a file": ["study", "table3", "-o", "{d}/afile"],
        "study -o under a file": ["study", "table3", "-o", "{d}/afile/s"],
        "study -o read-only": ["study", "table3", "-o", "{d}/readonly/s"],
        "study -o replaces the recipe": ["study", "{d}/log.csv", "-o", "{d}/log.csv"],
        "study -j 0": ["study", "table3", "-o", "{d}/s", "-j", "0"],
        # rig urdf
        "urdf load-mass inf": ["rig", "urdf", "lab4dof", "--load-mass", "inf"],
        "urdf load-mass -1": ["rig", "urdf", "lab4dof", "--load-mass", "-1"],
        "urdf load-mass 1e6": ["rig", "urdf", "lab4dof", "--load-mass", "1e6"],
        "urdf rig missing": ["rig", "urdf", "{d}/nope.toml"],
        "urdf -o under a file": ["rig", "urdf", "lab4dof", "-o", "{d}/afile/x.urdf"],
        "urdf -o the rig": ["rig", "urdf", "{d}/rig.toml", "-o", "{d}/rig.toml"],
        # live / sim-rig
        "live duration inf": ["live", "--can", "--emulate", "load_steps", "--duration", "inf"],
        "live duration nan": ["live", "--can", "--emulate", "load_steps", "--duration", "nan"],
        "live duration 1e300": ["live", "--can", "--emulate", "load_steps", "--duration", "1e300"],
        "live duration 1e7 (memory)": ["live", "--can", "--emulate", "load_steps", "--duration", "1e7"],
        "live duration -1": ["live", "--can", "--duration", "-1"],
        "live rate-limit inf": ["live", "--can", "--rate-limit", "inf"],
        "live bitrate -1": ["live", "--can", "--bitrate", "-1"],
        "live seed -1": ["live", "--can", "--emulate", "load_steps", "--seed", "-1"],
        "live load-mass 1e6": ["live", "--can", "--emulate", "load_steps", "--load-mass", "1e6"],
        "live emulate missing": ["live", "--can", "--emulate", "{d}/nope.toml", "--duration", "1"],
        "live no --can": ["live", "--duration", "1"],
        "live interface bogus": ["live", "--can", "--interface", "bogus", "--duration", "1"],
        "live -o under a file": ["live", "--can", "--emulate", "load_steps", "--duration", "1", "-o",
                                 "{d}/afile/x.mcap"],
        "live -o the rig": ["live", "--can", "--emulate", "load_steps", "--duration", "1",
                                 "--rig", "{d}/rig.toml", "-o", "{d}/rig.toml"],
        "live settings junk": ["live", "--can", "--settings", "{d}/junk.toml", "--duration", "1"],
        "sim-rig duration inf": ["sim-rig", "--can", "--duration", "inf"],
        "sim-rig duration 1e300": ["sim-rig", "--can", "--duration", "1e300"],
        "sim-rig duration 1e7 (memory)": ["sim-rig", "--can", "--duration", "1e7"],
        "sim-rig rig-seed -1": ["sim-rig", "--can", "--rig-seed", "-1"],
        "sim-rig load-mass 1e6": ["sim-rig", "--can", "--load-mass", "1e6", "--duration", "1"],
        "sim-rig scenario missing": ["sim-rig", "--can", "--scenario", "{d}/nope.toml"],
        "sim-rig interface bogus": ["sim-rig", "--can", "--interface", "bogus", "--duration", "1"],
        "sim-rig fault junk": ["sim-rig", "--can", "--fault", "oops", "--duration", "1"],
        "sim-rig fault at inf": ["sim-rig", "--can", "--fault", "silence@inf", "--duration", "1"],
        "estimate --estimate bogus": ["estimate", L, "--estimate", "everything"],
        "convert --format bogus": ["convert", L, "-o", "{d}/x", "--format", "zip"],
        "batch folder of junk": ["batch", "{d}/folder", "-o", "{d}/b"],
        "report junk": ["report", "{d}/junk.mcap", "-o", "{d}/rep"],
        "recipes copy unknown": ["recipes", "copy", "no_such_recipe", "{d}/folder"],
        "recipes copy into a file": ["recipes", "copy", "lab4dof", "{d}/afile"],
    }
    return cases


CASES = _cases()
#: cases whose refusal rests on permission bits alone, which root does not obey
PERMISSION_ONLY = {k for k in CASES if "read-only" in k}


def _digest(d: Path) -> dict:
    return {str(p.relative_to(d)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(d.rglob("*")) if p.is_file() and "readonly" not in p.parts}


@pytest.mark.parametrize("name", sorted(CASES))
def test_hostile_flags_and_files_end_in_one_error_line(env, name):
    if name in PERMISSION_ONLY and ROOT:
        pytest.skip("root writes in a read-only folder; the 'under a file' cases hold for root")
    before = _digest(env)
    args = [a.format(d=env) for a in CASES[name]]
    res = CliRunner().invoke(cli, args)
    out = res.output
    assert res.exit_code in (1, 2), f"{name}: exit {res.exit_code}\n{out}"
    assert isinstance(res.exception, SystemExit), f"{name}: {res.exception!r}\n{out}"
    assert "Traceback" not in out
    if res.exit_code == 1:
        errors = [ln for ln in res.stderr.splitlines() if ln.startswith("Error:")]
        assert len(errors) == 1 and res.stderr.strip().splitlines()[-1] == errors[0], f"{name}:\n{out}"
    else:
        assert "Usage:" in res.stderr and "Error:" in res.stderr, f"{name}:\n{out}"
    assert _digest(env) == before, f"{name}: an input changed"
    for p in env.rglob(".*"):
        assert not p.name.startswith((".o.csv", ".x.", ".hydrolog-probe")), f"{name}: left {p}"


def test_duration_1e7_is_refused_with_the_limit_stated(env):
    res = CliRunner().invoke(cli, ["simulate", "paper_p2p", "--duration", "1e7", "-o", str(env / "o.csv")])
    assert res.exit_code == 1
    assert "400000001 samples" in res.stderr and "the limit is" in res.stderr
    assert "longest run that fits" in res.stderr
    assert not (env / "o.csv").exists()


def test_an_unexpected_exception_is_one_error_line_and_debug_shows_it(monkeypatch):
    import hydrolog.cli.inspect as mod

    def boom(*a, **k):
        raise ZeroDivisionError("float division by zero")

    monkeypatch.setattr("hydrolog.io.inspect.inspect_log", boom)
    res = CliRunner().invoke(cli, ["inspect", "x.csv"])
    assert res.exit_code == 1
    assert res.stderr.strip().splitlines() == [
        f"Error: internal error: ZeroDivisionError: float division by zero (at {Path(__file__).name}:"
        f"{boom.__code__.co_firstlineno + 1}) (rerun with --debug for the traceback)"]
    res = CliRunner().invoke(cli, ["--debug", "inspect", "x.csv"])
    assert isinstance(res.exception, ZeroDivisionError)
    assert mod  # the command module was imported by the group


def test_ctrl_c_is_one_error_line(monkeypatch):
    def interrupt(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr("hydrolog.io.inspect.inspect_log", interrupt)
    res = CliRunner().invoke(cli, ["inspect", "x.csv"])
    assert res.exit_code == 1 and res.stderr.strip().splitlines() == ["Error: interrupted"]


def test_a_read_only_folder_is_refused_where_the_system_enforces_it(env):
    if ROOT or os.access(env / "readonly", os.W_OK):
        pytest.skip("permission bits are not enforced for this user")
    res = CliRunner().invoke(cli, ["convert", str(env / "log.csv"), "-o", str(env / "readonly" / "x.mcap")])
    assert res.exit_code == 1 and "readonly is not writable" in res.stderr


def test_nothing_is_read_when_the_output_is_refused(env, monkeypatch):
    called = []
    monkeypatch.setattr("hydrolog.io.read_log", lambda *a, **k: called.append(a))
    res = CliRunner().invoke(cli, ["estimate", str(env / "log.csv"), "-o", str(env / "log.csv")])
    assert res.exit_code == 1 and "is the input" in res.stderr
    assert called == []


def test_inputs_are_refused_through_other_spellings(env, tmp_path, monkeypatch):
    monkeypatch.chdir(env)
    link = tmp_path / "link.csv"
    link.symlink_to(env / "log.csv")
    for out in ("./log.csv", str(link), "folder/../log.csv"):
        res = CliRunner().invoke(cli, ["convert", "log.csv", "-o", out])
        assert res.exit_code == 1 and "is the input" in res.stderr, out
    shutil.rmtree(tmp_path)
