"""Shared fixtures."""

from pathlib import Path

import pytest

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
