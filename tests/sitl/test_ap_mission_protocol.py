"""Mission protocol, vehicle side, driven by pymavlink: uploads with lost requests, downloads,
error codes, clear, set current, and mission/fence/rally stored separately."""

from __future__ import annotations

import time

from sitl_ap_helpers import gcs_for, running_sitl

from sitl.vehicle.mission import RETRY_INTERVAL_S

HOME = (47.397742, 8.545594, 488.0)


def _items(n: int) -> list[dict]:
    return [dict(seq=i, frame=6, command=16 if i else 22, current=int(i == 0), autocontinue=1,
                 param1=0.0, param2=1.0, param3=0.0, param4=float("nan"),
                 x=int((HOME[0] + 1e-4 * i) * 1e7), y=int((HOME[1] + 1e-4 * i) * 1e7), z=10.0 + i)
            for i in range(n)]


def _upload(gcs, items: list[dict], mission_type: int = 0, drop: set[int] = frozenset()) -> tuple:
    """Upload, ignoring the first request for each seq in `drop`; returns (ack, request log)."""
    gcs.mav.mission_count_send(1, 1, len(items), mission_type)
    dropped: set[int] = set()
    log: list[tuple[float, int]] = []
    while True:
        msg = gcs.recv(["MISSION_REQUEST_INT", "MISSION_ACK"], 3.0)
        assert msg is not None, "vehicle went silent during upload"
        if msg.get_type() == "MISSION_ACK":
            return msg, log
        log.append((time.monotonic(), msg.seq))
        assert msg.target_system == 255 and msg.target_component == 190
        assert msg.mission_type == mission_type
        if msg.seq in drop and msg.seq not in dropped:
            dropped.add(msg.seq)  # "lost": never answered
            continue
        it = dict(items[msg.seq])
        gcs.mav.mission_item_int_send(1, 1, mission_type=mission_type, **it)


def _download(gcs, mission_type: int = 0) -> list:
    gcs.mav.mission_request_list_send(1, 1, mission_type)
    count = gcs.recv("MISSION_COUNT", 2.0)
    assert count is not None and count.mission_type == mission_type
    out = []
    for seq in range(count.count):
        gcs.mav.mission_request_int_send(1, 1, seq, mission_type)
        item = gcs.recv("MISSION_ITEM_INT", 2.0, lambda m, s=seq: m.seq == s)
        assert item is not None
        out.append(item)
    gcs.mav.mission_ack_send(1, 1, 0, mission_type)
    return out


def test_upload_download_round_trip_with_lost_requests() -> None:
    with running_sitl(speed=4.0) as sitl, gcs_for(sitl) as gcs:
        items = _items(6)
        ack, log = _upload(gcs, items, drop={0, 3})
        assert ack.type == 0 and ack.mission_type == 0
        seqs = [s for _, s in log]
        assert seqs.count(0) == 2 and seqs.count(3) == 2  # the vehicle re-requested each lost one
        t_first0, t_again0 = [t for t, s in log if s == 0]
        assert RETRY_INTERVAL_S * 0.8 <= t_again0 - t_first0 < RETRY_INTERVAL_S * 4
        got = _download(gcs)
        assert [(m.seq, m.command, m.frame, m.x, m.y, m.z) for m in got] == \
            [(i["seq"], i["command"], i["frame"], i["x"], i["y"], i["z"]) for i in items]
        assert sitl.autopilot.runner.items and len(sitl.autopilot.runner.items) == 6


def test_error_codes_keep_the_old_mission() -> None:
    with running_sitl(speed=4.0) as sitl, gcs_for(sitl) as gcs:
        assert _upload(gcs, _items(3))[0].type == 0
        bad_frame = _items(3)
        bad_frame[1]["frame"] = 1  # MAV_FRAME_LOCAL_NED for a NAV_WAYPOINT
        assert _upload(gcs, bad_frame)[0].type == 2   # MAV_MISSION_UNSUPPORTED_FRAME
        bad_cmd = _items(3)
        bad_cmd[2]["command"] = 36  # NAV_ARC_WAYPOINT: not a PX4 mission item
        assert _upload(gcs, bad_cmd)[0].type == 3     # MAV_MISSION_UNSUPPORTED
        bad_lat = _items(3)
        bad_lat[1]["x"] = 950_000_000
        assert _upload(gcs, bad_lat)[0].type == 10    # MAV_MISSION_INVALID_PARAM5_X
        # out-of-sequence item: answer request 0 with item 2
        gcs.mav.mission_count_send(1, 1, 3, 0)
        assert gcs.recv("MISSION_REQUEST_INT", 2.0).seq == 0
        gcs.mav.mission_item_int_send(1, 1, mission_type=0, **_items(3)[2])
        ack = gcs.recv("MISSION_ACK", 2.0)
        assert ack.type == 13                          # MAV_MISSION_INVALID_SEQUENCE
        gcs.mav.mission_count_send(1, 1, 5000, 0)
        assert gcs.recv("MISSION_ACK", 2.0).type == 4  # MAV_MISSION_NO_SPACE
        assert len(_download(gcs)) == 3                # the accepted mission survived


def test_types_are_separate_and_clear_and_set_current() -> None:
    with running_sitl(speed=4.0) as sitl, gcs_for(sitl) as gcs:
        assert _upload(gcs, _items(4))[0].type == 0
        fence = [dict(seq=i, frame=5, command=5001, current=0, autocontinue=0, param1=3.0, param2=0.0,
                      param3=0.0, param4=0.0, x=int((HOME[0] + d[0]) * 1e7), y=int((HOME[1] + d[1]) * 1e7),
                      z=0.0) for i, d in enumerate(((1e-3, 0), (0, 1e-3), (-1e-3, -1e-3)))]
        rally = [dict(seq=0, frame=6, command=5100, current=0, autocontinue=0, param1=0.0, param2=0.0,
                      param3=0.0, param4=0.0, x=int(HOME[0] * 1e7), y=int((HOME[1] + 5e-4) * 1e7), z=20.0)]
        assert _upload(gcs, fence, mission_type=1)[0].type == 0
        assert _upload(gcs, rally, mission_type=2)[0].type == 0
        wrong = [dict(rally[0], command=16)]
        assert _upload(gcs, wrong, mission_type=2)[0].type == 3
        assert (len(_download(gcs, 0)), len(_download(gcs, 1)), len(_download(gcs, 2))) == (4, 3, 1)

        gcs.mav.mission_set_current_send(1, 1, 2)
        cur = gcs.recv("MISSION_CURRENT", 2.0, lambda m: m.seq == 2)
        assert cur is not None and cur.total == 4 and cur.mission_state == 2  # NOT_STARTED
        gcs.mav.mission_set_current_send(1, 1, 9)
        text = gcs.recv("STATUSTEXT", 2.0)
        assert text is not None and "out of bounds" in text.text

        gcs.mav.mission_clear_all_send(1, 1, 1)
        assert gcs.recv("MISSION_ACK", 2.0).type == 0
        assert (len(_download(gcs, 0)), len(_download(gcs, 1)), len(_download(gcs, 2))) == (4, 0, 1)
        gcs.mav.mission_clear_all_send(1, 1, 255)
        assert gcs.recv("MISSION_ACK", 2.0).type == 0
        assert (len(_download(gcs, 0)), len(_download(gcs, 1)), len(_download(gcs, 2))) == (0, 0, 0)
        cur = gcs.recv("MISSION_CURRENT", 2.0)
        assert cur.total == 0 and cur.mission_state == 1  # NO_MISSION


def test_legacy_mission_request_is_answered_with_mission_item() -> None:
    with running_sitl(speed=4.0) as sitl, gcs_for(sitl) as gcs:
        items = _items(2)
        assert _upload(gcs, items)[0].type == 0
        gcs.mav.mission_request_send(1, 1, 1, 0)
        item = gcs.recv("MISSION_ITEM", 2.0)
        assert item is not None and item.seq == 1
        assert abs(item.x - items[1]["x"] * 1e-7) < 1e-6 and abs(item.y - items[1]["y"] * 1e-7) < 1e-6


def test_positionless_nav_items_are_accepted_in_the_mission_frame() -> None:
    """QGC writes RTL (and NAV_DELAY) in MAV_FRAME_MISSION; PX4 stores them."""
    from sitl.vehicle.mission import ACCEPTED, UNSUPPORTED_FRAME, MissionItem, validate

    def item(command: int, frame: int) -> MissionItem:
        return MissionItem(0, frame, command, 0, 1, 0.0, 0.0, 0.0, 0.0, 0, 0, 0.0)

    assert validate(item(20, 2)) == ACCEPTED       # NAV_RETURN_TO_LAUNCH
    assert validate(item(93, 2)) == ACCEPTED       # NAV_DELAY
    assert validate(item(16, 2)) == UNSUPPORTED_FRAME  # a waypoint needs a global frame
