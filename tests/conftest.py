"""Shared fixtures: the public test data in ../shared/testdata (never copied here)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

# The tests read tlogs and talk to vehicles with pymavlink's mavutil directly, which speaks
# MAVLink 2 only when this is set before its import. mavplan itself never sets it (it uses
# the v20 dialect explicitly, see mavplan.link._mavlink); only this test process does.
os.environ.setdefault("MAVLINK20", "1")

REPO_ROOT = Path(__file__).resolve().parents[1]
SHARED_TESTDATA = REPO_ROOT.parent / "shared" / "testdata"
MISSIONS_DIR = REPO_ROOT / "missions"


@pytest.fixture(scope="session")
def testdata() -> Path:
    """Path to ../shared/testdata; tests that need it skip where it is absent."""
    if not SHARED_TESTDATA.is_dir():
        pytest.skip(f"shared test data not found at {SHARED_TESTDATA}")
    return SHARED_TESTDATA


@pytest.fixture(scope="session")
def missions_dir() -> Path:
    return MISSIONS_DIR
