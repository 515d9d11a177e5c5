"""The public WPL missions in ../shared/testdata, flown in AUTO.MISSION: every NAV item is
reached, or the plan/item is refused with a reason (MISSION_ACK code or STATUSTEXT)."""

from __future__ import annotations

import math
import time
from pathlib import Path

from pymavlink import mavwp
from sitl_ap_helpers import gcs_for, running_sitl

from sitl.vehicle.geo import Home
from sitl.vehicle.flight.mission_runner import COMPLETE

NAV = {16, 17, 18, 19, 20, 21, 22, 31, 36, 82, 84, 85, 93, 94}
REACH_M = 3000.0
FAST = {"MPC_XY_CRUISE": 12.0, "RTL_RETURN_ALT": 30.0, "COM_DISARM_LAND": 0.5}


def _load(path: Path) -> tuple[Home | None, list]:
    loader = mavwp.MAVWPLoader()
    loader.load(str(path))
    wps = [loader.wp(i) for i in range(loader.count())]
    first = wps[0]
    if first.command == 16 and first.frame == 0 and first.seq == 0:
        home = Home(first.x, first.y, first.z) if (first.x, first.y) != (0.0, 0.0) else None
        return home, wps[1:]
    return None, wps


def _within_reach(home: Home, items: list) -> bool:
    for it in items:
        if it.frame in (0, 3, 5, 6) and (it.x, it.y) != (0.0, 0.0):
            n, e, _ = home.to_ned(it.x, it.y, home.alt_m)
            if math.hypot(n, e) > REACH_M:
                return False
    return True


def _upload(gcs, items: list) -> int:
    gcs.mav.mission_count_send(1, 1, len(items), 0)
    while True:
        msg = gcs.recv(["MISSION_REQUEST_INT", "MISSION_ACK"], 3.0)
        assert msg is not None
        if msg.get_type() == "MISSION_ACK":
            return msg.type
        it = items[msg.seq]
        gcs.mav.mission_item_int_send(1, 1, msg.seq, it.frame, it.command, int(msg.seq == 0), it.autocontinue,
                                      it.param1, it.param2, it.param3, it.param4,
                                      int(round(it.x * 1e7)), int(round(it.y * 1e7)), it.z, 0)


def _missions(root: Path) -> list[Path]:
    return sorted((root / "missions" / "wpl").glob("*.txt"))


def test_testdata_missions(testdata: Path) -> None:
    flown, refused = [], []
    for path in _missions(testdata):
        home, items = _load(path)
        if home is None or not items or not _within_reach(home, items):
            continue
        outcome = _fly(home, items)
        (flown if outcome[0] == "flown" else refused).append((path.name, outcome))
    assert len(flown) >= 6, (flown, refused)
    for name, (_, reason) in refused:
        assert reason, name


def _fly(home: Home, items: list) -> tuple[str, str]:
    with running_sitl(speed=0.0, home=home, params=dict(FAST), physics_rate_hz=500.0) as sitl, gcs_for(sitl) as gcs:
        ap = sitl.autopilot
        result = _upload(gcs, items)
        if result != 0:
            texts = [t for _, _, t in ap.statustexts if "rejected" in t]
            assert result in (2, 3, 10, 11, 12) and texts, (result, list(ap.statustexts))
            return "refused", f"MISSION_ACK {result}: {texts[-1]}"
        deadline = time.monotonic() + 5
        while not ap.prearm_ok and time.monotonic() < deadline:
            time.sleep(0.01)
        assert gcs.command(400, 1).result == 0
        ack = gcs.command(300, 0, 0)
        if ack.result != 0:
            texts = [t for _, _, t in ap.statustexts if "denied" in t or "rejected" in t]
            assert texts
            return "refused", texts[-1]
        nav_seqs = {i for i, it in enumerate(items) if it.command in NAV}
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            with sitl.lock:
                reached = {seq for _, seq in ap.reached_events}
                skipped = {int(t.split()[2].rstrip(":")) for _, _, t in ap.statustexts if "skipped" in t}
                done = ap.runner.state == COMPLETE
            if done or nav_seqs <= reached | skipped:
                break
            time.sleep(0.02)
        missing = nav_seqs - reached - skipped
        assert not missing, (missing, list(ap.statustexts))
        assert ap.handler_errors == 0
        assert ap.sim.status.name == "RUNNING"
        return "flown", f"{len(reached & nav_seqs)} reached, {len(skipped & nav_seqs)} skipped in {ap.now_s:.0f} s"


if __name__ == "__main__":  # figures for a quick look: python tests/sitl/test_ap_testdata_missions.py
    root = Path(__file__).resolve().parents[2].parent / "shared" / "testdata"
    for p in _missions(root):
        h, its = _load(p)
        if h is None or not its or not _within_reach(h, its):
            print(f"{p.name}: not within reach / no home")
            continue
        t = time.monotonic()
        print(p.name, _fly(h, its), f"{time.monotonic() - t:.1f} s wall")
