"""Reader against the six real tlogs: golden figures from SOURCES.md, cross-checked with pymavlink."""

from __future__ import annotations

import collections
from pathlib import Path

import numpy as np
import pytest
from pymavlink import mavutil

from mavplan.tlog import Tlog

KEY_TYPES = ("HEARTBEAT", "ATTITUDE", "GLOBAL_POSITION_INT", "LOCAL_POSITION_NED", "GPS_RAW_INT",
             "VFR_HUD", "SYS_STATUS", "MISSION_CURRENT", "MISSION_ITEM_REACHED", "MISSION_ITEM",
             "MISSION_ITEM_INT", "STATUSTEXT", "PARAM_VALUE")

# From ../shared/testdata/SOURCES.md (pymavlink 2.4.50, ardupilotmega, robust_parsing):
# good messages, types, BAD_DATA, (v1, v2), duration s, key counts in KEY_TYPES order.
GOLDEN = {
    "bruno_20211202-132614.tlog": (12023, 33, 0, (0, 12023), 479,
                                   (489, 478, 478, 464, 478, 477, 478, 478, 36, 0, 0, 82, 29)),
    "codelever_2013-10-13_18-50-10.tlog": (19359, 23, 0, (19359, 0), 630,
                                           (1217, 3316, 1177, 0, 781, 3274, 789, 780, 0, 1, 0, 32,
                                            272)),
    "dronekit_flight.tlog": (75477, 35, 1314, (75477, 0), 1377,
                             (2421, 2829, 2833, 1161, 2858, 2815, 2868, 2860, 0, 0, 0, 25, 497)),
    "uavlogviewer_vtol.tlog": (23894, 41, 0, (23894, 0), 208,
                               (199, 888, 807, 807, 799, 878, 796, 798, 2, 260, 10, 10, 1147)),
    "ardusub_small.tlog": (35912, 46, 4, (0, 35912), 263,
                           (1056, 5245, 792, 792, 528, 3060, 528, 528, 0, 0, 0, 4, 888)),
    "bruno_2021-12-08-14-59-44.tlog": (18951, 42, 0, (1079, 17872), 326,
                                       (654, 1296, 648, 648, 648, 1296, 649, 648, 0, 0, 37, 33,
                                        991)),
}
# The two logs where pymavlink's own pass is worth its time: mixed v1/v2, and bad packets.
CROSS_CHECKED = ("bruno_2021-12-08-14-59-44.tlog", "ardusub_small.tlog")


def _pymavlink_pass(path: Path) -> dict[str, object]:
    conn = mavutil.mavlink_connection(str(path), dialect="ardupilotmega", robust_parsing=True)
    counts: collections.Counter[str] = collections.Counter()
    versions: collections.Counter[int] = collections.Counter()
    sequence: list[tuple[str, int]] = []
    gpi: list[tuple[int, ...]] = []
    try:
        while (msg := conn.recv_match()) is not None:
            kind = msg.get_type()
            counts[kind] += 1
            if kind == "BAD_DATA":
                continue
            versions[2 if msg.get_msgbuf()[0] == 0xFD else 1] += 1
            sequence.append((kind, round(msg._timestamp * 1e6)))
            if kind == "GLOBAL_POSITION_INT":
                gpi.append((msg.lat, msg.lon, msg.relative_alt, msg.vx, msg.hdg))
    finally:
        conn.close()
    return {"counts": counts, "versions": versions, "sequence": sequence, "gpi": gpi}


@pytest.fixture(scope="session")
def pymavlink_reference(testdata: Path) -> dict[str, dict[str, object]]:
    return {name: _pymavlink_pass(testdata / "tlogs" / name) for name in CROSS_CHECKED}


@pytest.fixture(scope="session")
def real_tlogs(testdata: Path) -> dict[str, Tlog]:
    return {name: Tlog.open(testdata / "tlogs" / name) for name in GOLDEN}


@pytest.mark.parametrize("name", sorted(GOLDEN))
def test_golden_figures(real_tlogs: dict[str, Tlog], name: str) -> None:
    good, types, bad, (v1, v2), duration, keys = GOLDEN[name]
    stats = real_tlogs[name].stats()
    assert stats.good == good
    assert len(stats.counts) == types
    assert stats.bad_crc + stats.unknown_msgid == bad
    assert (stats.mavlink1, stats.mavlink2) == (v1, v2)
    assert round(stats.duration_s) == duration
    assert tuple(stats.counts.get(t, 0) for t in KEY_TYPES) == keys
    assert stats.garbage_bytes == 0 and stats.backward_jumps == 0


def test_dronekit_bad_packets_are_msgid_142(real_tlogs: dict[str, Tlog]) -> None:
    stats = real_tlogs["dronekit_flight.tlog"].stats()
    assert stats.bad_crc_by_msgid == {142: 1314}
    # Both 2013/2015 logs end in a partial record, which pymavlink silently drops too.
    assert stats.truncated_tail_bytes == 19
    assert real_tlogs["codelever_2013-10-13_18-50-10.tlog"].stats().truncated_tail_bytes == 9


@pytest.mark.parametrize("name", CROSS_CHECKED)
def test_counts_and_order_match_pymavlink(real_tlogs: dict[str, Tlog], name: str,
                                          pymavlink_reference: dict[str, dict[str, object]]
                                          ) -> None:
    ref = pymavlink_reference[name]
    tlog = real_tlogs[name]
    stats = tlog.stats()
    ref_counts = dict(ref["counts"])  # type: ignore[call-overload]
    assert stats.bad_crc + stats.unknown_msgid == ref_counts.pop("BAD_DATA", 0)
    assert stats.counts == ref_counts
    versions = ref["versions"]
    assert (stats.mavlink1, stats.mavlink2) == (versions[1], versions[2])  # type: ignore[index]
    ours = [(msg.get_type(), t) for t, msg in tlog.messages()]
    assert ours == ref["sequence"]


@pytest.mark.parametrize("name", CROSS_CHECKED)
def test_selective_decode_equals_pymavlink(real_tlogs: dict[str, Tlog], name: str,
                                           pymavlink_reference: dict[str, dict[str, object]]
                                           ) -> None:
    gpi = real_tlogs[name].select("GLOBAL_POSITION_INT", ["lat", "lon", "relative_alt", "vx",
                                                          "hdg"])
    ours = list(zip(*(gpi[f].tolist() for f in ("lat", "lon", "relative_alt", "vx", "hdg"))))
    assert ours == pymavlink_reference[name]["gpi"]
    times = [t for kind, t in pymavlink_reference[name]["sequence"]  # type: ignore[attr-defined]
             if kind == "GLOBAL_POSITION_INT"]
    assert gpi.time_us.tolist() == times


def test_select_strings_arrays_and_sources(real_tlogs: dict[str, Tlog]) -> None:
    tlog = real_tlogs["bruno_20211202-132614.tlog"]
    text = tlog.select("STATUSTEXT")
    assert len(text) == 82
    assert any(t == b"Mission: 1 Takeoff" for t in text["text"].tolist())
    rc = tlog.select("RC_CHANNELS")
    assert len(rc) == tlog.stats().counts["RC_CHANNELS"] and rc["chan1_raw"].dtype == np.uint16
    hb = tlog.select("HEARTBEAT", sysid=10, compid=1)
    assert len(hb) == 489 and set(hb["autopilot"].tolist()) == {3}
    gps = real_tlogs["codelever_2013-10-13_18-50-10.tlog"].select("GPS_RAW_INT")
    # MAVLink 1 packets carry no extension fields: they decode as zeros.
    assert len(gps) == 781 and not gps["alt_ellipsoid"].any()
    assert np.all(np.abs(gps["lat"][gps["fix_type"] >= 3] * 1e-7 - 41.19) < 0.1)
