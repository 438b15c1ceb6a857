"""Shared fixtures."""

from pathlib import Path

import pytest
from hypothesis import HealthCheck, settings

# No per-example deadline: CI shares 2 cores, and speed is measured in benchmarks/, not here.
settings.register_profile("hydrolog", deadline=None, suppress_health_check=[HealthCheck.too_slow])
settings.load_profile("hydrolog")

REPO = Path(__file__).resolve().parent.parent
FIXTURES = REPO.parent / "shared" / "fixtures"


@pytest.fixture(scope="session")
def rig():
    from hydrolog.rig import load_rig

    return load_rig("lab4dof")


@pytest.fixture(scope="session")
def fixtures_dir():
    if not FIXTURES.is_dir():
        pytest.skip(f"real recorded fixtures not found at {FIXTURES}")
    return FIXTURES


def _python_json(code: str, block_numba: bool = False):
    """Run ``code`` in a fresh interpreter from the repository (with numba blocked: the plain
    Python fallback of :mod:`hydrolog.compiled`) and return the JSON its last line prints."""
    import json
    import os
    import subprocess
    import sys

    if block_numba:
        code = "import sys\nsys.modules['numba'] = None\n" + code
    env = dict(os.environ, PYTHONPATH=str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, cwd=REPO,
                         timeout=600)
    assert res.returncode == 0, res.stderr
    return json.loads(res.stdout.strip().splitlines()[-1])


@pytest.fixture
def python_json():
    """``python_json(code, block_numba=False)``: the JSON printed by ``code`` run in a new process."""
    return _python_json


def _check_self_contained_html(path):
    """A report page that opens offline: its images inline (data: URIs), no external reference."""
    import re

    page = Path(path).read_text()
    assert page.startswith("<!DOCTYPE html>") and "</html>" in page
    srcs = re.findall(r'(?:src|href)\s*=\s*"([^"]*)"', page)
    assert srcs and all(s.startswith("data:image/png;base64,") for s in srcs), srcs[:3]
    assert not re.search(r"https?://|<link\b|<script\b|url\(", page)
    return page


@pytest.fixture
def self_contained_html():
    """Check an HTML page is self-contained (inline images, no external link); returns its text."""
    return _check_self_contained_html
