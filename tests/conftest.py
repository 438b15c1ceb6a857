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
