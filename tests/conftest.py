"""Shared fixtures: the public test data in ../shared/testdata (never copied here)."""

from __future__ import annotations

import gc
import os
from collections.abc import Iterator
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


# Flights against a simulator paced to the wall clock (tracking, failsafe and link timing
# asserts) run one after another on one xdist worker, so at most one of them shares the
# machine with the CPU-bound tests on the other: two at once on 2 cores skew their timing.
PACED_FLIGHT_FILES = (
    "fly/",
    "reliability/test_fault_",
    "reliability/test_security_",
    "report/test_report_fly.py",
    "link/test_link_timesync.py",
    "sitl/test_ardupilot_mavproxy.py",
    "sitl/test_ardupilot_mavsdk.py",
    "sitl/test_ap_mavsdk.py",
    "sitl/test_ap_mavproxy.py",
    "sitl/test_fleet_mavsdk.py",
)


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    tests_root = Path(__file__).resolve().parent
    for item in items:
        relative = Path(item.path).resolve().relative_to(tests_root).as_posix()
        if relative.startswith(PACED_FLIGHT_FILES):
            item.add_marker(pytest.mark.xdist_group("paced_flights"))


_PACED_FLAG = "paced-flights-running"
_priority_lowered = False


@pytest.fixture(autouse=True)
def _paced_flights_come_first(request: pytest.FixtureRequest,
                              tmp_path_factory: pytest.TempPathFactory) -> Iterator[None]:
    """Under xdist, once the paced flights have started on one worker, the other worker runs
    its tests at a lower CPU priority (nice +10): on 2 cores a CPU-bound test beside a 5×
    flight stalls its ground station or simulator for tens of milliseconds, tens of
    centimetres of tracking. Lowered once, a worker stays lowered (raising needs privileges);
    the flights' worker is only lowered after its flights."""
    global _priority_lowered
    if request.node.get_closest_marker("xdist_group") is not None:   # a paced flight
        # Everything earlier tests left in this process is moved out of the collector's sight:
        # a full collection of a worker's heap after hundreds of tests (over 200 000
        # objects) pauses every thread for ~200 ms, a second of vehicle time at 5×, which a
        # paced flight's ground station reads as a link loss. Frozen objects are never
        # collected (garbage among them stays; a test worker's memory is plentiful).
        gc.freeze()
    if not os.environ.get("PYTEST_XDIST_WORKER"):
        yield
        return
    flag = tmp_path_factory.getbasetemp().parent / _PACED_FLAG   # shared by this run's workers
    if request.node.get_closest_marker("xdist_group") is not None:
        flag.touch()
    elif not _priority_lowered and flag.exists():
        os.nice(10)
        _priority_lowered = True
    yield
