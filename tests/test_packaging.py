"""hydrolog installs like any other package: an sdist carries the recipes, the wheel built from it
runs every main command from an empty folder, not editable; and the declared dependencies are
the imported ones."""

import os
import re
import shutil
import subprocess
import sys
import sysconfig
import tarfile
import tomllib
import zipfile
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SAMPLES = REPO / "sample_logs"

#: distribution name -> the modules it is imported as (when they differ from the name); any one counts
IMPORT_NAME = {"python-can": ("can",), "mcap-ros2-support": ("mcap_ros2",), "pin": ("pinocchio",),
               "dask": ("dask", "distributed")}   # dask[distributed]: the scheduler client is `distributed`

#: what the build copies: the package, the recipes, the build files
SOURCES = ("hydrolog", "recipes", "setup.py", "pyproject.toml", "README.md")


def _recipe_files() -> set[str]:
    return {str(p.relative_to(REPO / "recipes")) for p in (REPO / "recipes").rglob("*")
            if p.is_file() and "__pycache__" not in p.parts}


def _clean_env(**extra) -> dict:
    """The environment without anything that would put the source tree on sys.path."""
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME", "HYDROLOG_RECIPES")}
    env.update(extra)
    return env


def _run(args, cwd, timeout=600, **kw):
    res = subprocess.run([str(a) for a in args], cwd=cwd, capture_output=True, text=True,
                         timeout=timeout, env=_clean_env(), **kw)
    assert res.returncode == 0, f"{' '.join(map(str, args))}\n{res.stdout}\n{res.stderr}"
    return res.stdout


@pytest.fixture(scope="module")
def dist(tmp_path_factory):
    """sdist of a copy of the source tree, then the wheel pip builds from that sdist."""
    root = tmp_path_factory.mktemp("build")
    src = root / "src"
    src.mkdir()
    ignore = shutil.ignore_patterns("__pycache__", "*.egg-info", "build")
    for name in SOURCES:
        p = REPO / name
        (shutil.copytree(p, src / name, ignore=ignore) if p.is_dir() else shutil.copy(p, src / name))
    out = root / "dist"
    out.mkdir()
    code = "import sys, setuptools.build_meta as b; print(b.build_sdist(sys.argv[1]))"
    sdist = out / _run([sys.executable, "-c", code, out], cwd=src).strip().splitlines()[-1]
    _run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "-w", out, sdist], cwd=root)
    wheel = next(out.glob("hydrolog-*.whl"))
    return sdist, wheel


def test_sdist_and_wheel_carry_every_recipe(dist):
    sdist, wheel = dist
    with tarfile.open(sdist) as tf:
        names = tf.getnames()
    top = names[0].split("/")[0]
    in_sdist = {n[len(top) + len("/recipes/"):] for n in names if n.startswith(f"{top}/recipes/")}
    assert _recipe_files() <= in_sdist
    with zipfile.ZipFile(wheel) as zf:
        in_wheel = {n[len("hydrolog/_recipes/"):] for n in zf.namelist() if n.startswith("hydrolog/_recipes/")}
        assert "hydrolog/__main__.py" in zf.namelist()
    assert in_wheel == _recipe_files()


@pytest.fixture(scope="module")
def venv(dist, tmp_path_factory):
    """A fresh venv with the wheel installed, not editable; its dependencies are this
    interpreter's (a .pth naming our site-packages, whose own .pth files, such as an editable
    install's finder, are not run from there)."""
    _, wheel = dist
    root = tmp_path_factory.mktemp("venv")
    env_dir = root / "venv"
    _run([sys.executable, "-m", "venv", "--without-pip", env_dir], cwd=root)
    py = env_dir / "bin" / "python"
    site = Path(_run([py, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"], cwd=root).strip())
    ours = dict.fromkeys([sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"]])
    (site / "_hydrolog_test_deps.pth").write_text("\n".join(ours) + "\n")
    _run([sys.executable, "-m", "pip", "--python", py, "install", "-q", "--no-deps", "--no-index", wheel], cwd=root)
    return env_dir


def test_installed_wheel_runs_every_main_command_from_an_empty_folder(venv, tmp_path):
    py, exe = venv / "bin" / "python", venv / "bin" / "hydrolog"
    work = tmp_path / "work"
    work.mkdir()
    for name in ("p2p_5kg.csv", "p2p_5kg.meta.json", "p2p_empty.mcap"):
        shutil.copy(SAMPLES / name, work / name)
    where = _run([py, "-c", "import hydrolog, hydrolog.recipes as r; print(hydrolog.__file__); print(r.RECIPES)"],
                 cwd=work).split()
    site = Path(_run([py, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"], cwd=work).strip())
    assert Path(where[0]) == site / "hydrolog" / "__init__.py"          # the wheel's, not the tree's
    assert Path(where[1]) == site / "hydrolog" / "_recipes"
    assert REPO not in Path(where[0]).parents and REPO not in work.parents

    out = _run([exe, "estimate", "p2p_5kg.csv"], cwd=work)
    assert "payload" in out and "kg" in out
    out = _run([exe, "calibrate", "p2p_empty.mcap", "-o", "my_rig.toml"], cwd=work)
    assert (work / "my_rig.toml").is_file()
    _run([exe, "simulate", "paper_p2p", "--duration", "2", "-o", "sim.csv"], cwd=work)
    assert (work / "sim.csv").is_file()
    assert "<robot" in _run([exe, "rig", "urdf", "lab4dof"], cwd=work)
    assert "payload" in _run([exe, "live", "--can", "--emulate", "load_steps", "--duration", "3"], cwd=work)
    assert "Usage:" in _run([exe, "study", "table3", "--help"], cwd=work)
    listing = _run([exe, "recipes"], cwd=work)
    assert str(site / "hydrolog" / "_recipes") in listing and "lab4dof" in listing
    assert _run([py, "-m", "hydrolog", "--help"], cwd=work) == _run([exe, "--help"], cwd=work)


def _declared() -> dict[str, list[str]]:
    data = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]
    out = {"runtime": data["dependencies"]}
    out.update(data.get("optional-dependencies", {}))
    return out


def _dist_name(req: str) -> str:
    return re.match(r"[A-Za-z0-9_.-]+", req).group(0).lower()


def _imported(folders) -> set[str]:
    pat = re.compile(r"^\s*(?:from\s+([A-Za-z_]\w*)[\w.]*\s+import|import\s+([A-Za-z_]\w*))"
                     r"|importorskip\(\s*[\"'](\w+)", re.M)
    found = set()
    for folder in folders:
        for p in (REPO / folder).rglob("*.py"):
            for groups in pat.findall(p.read_text()):
                found.update(g for g in groups if g)
    return found


def test_every_declared_dependency_is_imported():
    runtime = _imported(["hydrolog"])
    anywhere = runtime | _imported(["tests", "benchmarks"])
    unused = []
    for extra, reqs in _declared().items():
        for req in reqs:
            mods = IMPORT_NAME.get(_dist_name(req), (_dist_name(req).replace("-", "_"),))
            if not set(mods) & (runtime if extra == "runtime" else anywhere):
                unused.append(f"{extra}: {req} (import {' or '.join(mods)})")
    assert not unused, f"declared but never imported: {unused}"


def test_the_readme_keeps_the_two_setup_commands_and_ci_runs_the_test_one():
    readme = (REPO / "README.md").read_text()
    blocks = re.findall(r"```bash\n(.*?)```", readme, re.S)
    assert blocks[0].strip().startswith("python3 -m venv .venv && .venv/bin/pip install")
    test_cmd = blocks[1].strip()
    assert test_cmd in (REPO / ".ci" / "run").read_text()
