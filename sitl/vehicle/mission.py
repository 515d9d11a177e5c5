"""Vehicle side of the MAVLink mission protocol (devguide services/mission.md, PX4 flavour).

Mission, fence and rally plans are stored separately. Uploads are atomic: a plan replaces the
stored one only after every item arrived and validated. The vehicle re-requests an item when
the ground station is silent (MAVProxy sends MISSION_COUNT only once), on the wall clock,
because the partner's own timeouts are wall-clock whatever the simulation speed.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, replace

MISSION, FENCE, RALLY, ALL_TYPES = 0, 1, 2, 255
ACCEPTED, ERROR, UNSUPPORTED_FRAME, UNSUPPORTED, NO_SPACE = 0, 1, 2, 3, 4
INVALID_PARAM5_X, INVALID_PARAM6_Y, INVALID_PARAM7 = 10, 11, 12
INVALID_SEQUENCE, DENIED, OPERATION_CANCELLED = 13, 14, 15

MAX_ITEMS = 2000
RETRY_INTERVAL_S = 0.3
MAX_RETRIES = 10

GLOBAL_FRAMES = {0, 3, 5, 6}          # GLOBAL, GLOBAL_RELATIVE_ALT and their _INT twins
FRAME_MISSION = 2
# Commands PX4 stores (navigator/mission item parsing); others are refused as UNSUPPORTED.
NAV_COMMANDS = {16, 17, 18, 19, 20, 21, 22, 31, 84, 85, 93}
# NAV commands without a position (RTL, NAV_DELAY): QGC writes them in MAV_FRAME_MISSION.
POSITIONLESS_NAV_COMMANDS = {20, 93}
DO_COMMANDS = {112, 113, 114, 115, 177, 178, 179, 183, 184, 189, 194, 195, 196, 197, 201,
               203, 204, 205, 206, 208, 211, 214, 530, 531, 532, 1000, 1001, 2000, 2001,
               2003, 2004, 2500, 2501, 3000, 42600}
FENCE_COMMANDS = {5000, 5001, 5002, 5003, 5004}
RALLY_COMMANDS = {5100}


@dataclass(frozen=True)
class MissionItem:
    """One stored item, field for field as MISSION_ITEM_INT (x, y = deg·1e7 in global frames)."""

    seq: int
    frame: int
    command: int
    current: int
    autocontinue: int
    param1: float
    param2: float
    param3: float
    param4: float
    x: int
    y: int
    z: float
    mission_type: int = MISSION

    @property
    def lat_deg(self) -> float:
        return self.x * 1e-7

    @property
    def lon_deg(self) -> float:
        return self.y * 1e-7


def validate(item: MissionItem) -> int:
    """MAV_MISSION_RESULT for one uploaded item (ACCEPTED when storable)."""
    allowed = {MISSION: NAV_COMMANDS | DO_COMMANDS, FENCE: FENCE_COMMANDS,
               RALLY: RALLY_COMMANDS}.get(item.mission_type)
    if allowed is None or item.command not in allowed:
        return UNSUPPORTED
    positional = (item.command in NAV_COMMANDS - POSITIONLESS_NAV_COMMANDS
                  or item.mission_type != MISSION)
    if positional and item.frame not in GLOBAL_FRAMES:
        return UNSUPPORTED_FRAME
    if not positional and item.frame not in GLOBAL_FRAMES | {FRAME_MISSION}:
        return UNSUPPORTED_FRAME
    if positional:
        if abs(item.x) > 900_000_000:
            return INVALID_PARAM5_X
        if abs(item.y) > 1_800_000_000:
            return INVALID_PARAM6_Y
        if not math.isfinite(item.z) and item.command not in (20,):
            return INVALID_PARAM7
    return ACCEPTED


def item_from_message(msg: object, mission_type: int) -> MissionItem:
    """MissionItem from MISSION_ITEM_INT, or from legacy MISSION_ITEM (float lat/lon)."""
    m = msg
    x, y = m.x, m.y  # type: ignore[attr-defined]
    if m.get_type() == "MISSION_ITEM":  # type: ignore[attr-defined]
        scale = 1e7 if m.frame in GLOBAL_FRAMES else 1e4  # type: ignore[attr-defined]
        x = int(round(x * scale)) if math.isfinite(x) and abs(x) < 1e4 else 2**31 - 1
        y = int(round(y * scale)) if math.isfinite(y) and abs(y) < 1e4 else 2**31 - 1
    return MissionItem(m.seq, m.frame, m.command, m.current, m.autocontinue,  # type: ignore[attr-defined]
                       m.param1, m.param2, m.param3, m.param4, int(x), int(y), m.z,  # type: ignore[attr-defined]
                       mission_type)


@dataclass
class _Upload:
    partner: tuple[int, int]
    mission_type: int
    count: int
    items: list[MissionItem]
    last_request_wall_s: float
    retries: int = 0


class MissionProtocol:
    """Serves the mission protocol; `send(name, **fields)` emits one message by pymavlink name."""

    def __init__(self, send: Callable[..., None], on_changed: Callable[[int], None],
                 on_set_current: Callable[[int], bool], statustext: Callable[[int, str], None],
                 clock: Callable[[], float] = time.monotonic,
                 validate: Callable[[MissionItem], int] = validate) -> None:
        self._send = send
        self._on_changed = on_changed
        self._on_set_current = on_set_current
        self._statustext = statustext
        self._clock = clock
        self.validate = validate   # personality: what is storable (MAV_MISSION_RESULT)
        self.plans: dict[int, list[MissionItem]] = {MISSION: [], FENCE: [], RALLY: []}
        self.plan_ids: dict[int, int] = {MISSION: 0, FENCE: 0, RALLY: 0}
        self._upload: _Upload | None = None
        self._last_done: tuple[tuple[int, int], int, int] | None = None

    # -- inbound -----------------------------------------------------------------------
    def handle(self, msg: object, src: tuple[int, int]) -> None:
        kind = msg.get_type()  # type: ignore[attr-defined]
        mtype = getattr(msg, "mission_type", MISSION)
        if kind == "MISSION_COUNT":
            self._start_upload(src, mtype, msg.count)  # type: ignore[attr-defined]
        elif kind in ("MISSION_ITEM_INT", "MISSION_ITEM"):
            self._receive_item(msg, src, mtype)
        elif kind == "MISSION_REQUEST_LIST":
            plan = self.plans.get(mtype)
            if plan is None:
                self._ack(src, mtype, UNSUPPORTED)
                return
            self._send("mission_count", target_system=src[0], target_component=src[1],
                       count=len(plan), mission_type=mtype)
        elif kind in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
            self._serve_item(src, mtype, msg.seq, integer=kind == "MISSION_REQUEST_INT")  # type: ignore[attr-defined]
        elif kind == "MISSION_CLEAR_ALL":
            for t in ((MISSION, FENCE, RALLY) if mtype == ALL_TYPES else (mtype,)):
                if t in self.plans:
                    self._replace(t, [])
            self._ack(src, mtype, ACCEPTED if mtype in self.plans or mtype == ALL_TYPES else UNSUPPORTED)
        elif kind == "MISSION_SET_CURRENT":
            if not self._on_set_current(msg.seq):  # type: ignore[attr-defined]
                self._statustext(4, f"Mission set current {msg.seq} out of bounds")  # type: ignore[attr-defined]
        # MISSION_ACK from the GCS ends a download; nothing to keep.

    def poll(self) -> None:
        """Re-request the awaited item when the partner has been silent (wall clock)."""
        up = self._upload
        if up is None or self._clock() - up.last_request_wall_s < RETRY_INTERVAL_S:
            return
        if up.retries >= MAX_RETRIES:
            self._upload = None
            self._ack(up.partner, up.mission_type, OPERATION_CANCELLED)
            self._statustext(4, "Mission upload timed out")
            return
        up.retries += 1
        self._request(up)

    def store(self, mission_type: int, items: list[MissionItem]) -> None:
        """The vehicle's own edit of a stored plan (ArduPilot's item 0 follows home): replaced
        without a change notification, as no client uploaded it."""
        self.plans[mission_type] = list(items)

    @property
    def upload_in_progress(self) -> bool:
        return self._upload is not None

    # -- upload --------------------------------------------------------------------------
    def _start_upload(self, src: tuple[int, int], mtype: int, count: int) -> None:
        if mtype not in self.plans:
            self._ack(src, mtype, UNSUPPORTED)
            return
        if count > MAX_ITEMS:
            self._ack(src, mtype, NO_SPACE)
            return
        if count == 0:
            self._upload = None
            self._replace(mtype, [])
            self._ack(src, mtype, ACCEPTED)
            return
        self._upload = _Upload(src, mtype, count, [], self._clock())
        self._request(self._upload)

    def _request(self, up: _Upload) -> None:
        up.last_request_wall_s = self._clock()
        self._send("mission_request_int", target_system=up.partner[0], target_component=up.partner[1],
                   seq=len(up.items), mission_type=up.mission_type)

    def _receive_item(self, msg: object, src: tuple[int, int], mtype: int) -> None:
        up = self._upload
        seq = msg.seq  # type: ignore[attr-defined]
        if up is None or up.partner != src or up.mission_type != mtype:
            done = self._last_done
            if done is not None and done == (src, mtype, seq):
                self._ack(src, mtype, ACCEPTED)  # our ACK was lost: repeat it
            return
        expected = len(up.items)
        if seq < expected:  # duplicate of an item we already have
            self._request(up)
            return
        if seq > expected:
            self._upload = None
            self._ack(src, mtype, INVALID_SEQUENCE)
            return
        item = item_from_message(msg, mtype)
        result = self.validate(item)
        if result != ACCEPTED:
            self._upload = None
            self._statustext(3, f"Mission item {seq} rejected: command {item.command} frame {item.frame}")
            self._ack(src, mtype, result)
            return
        up.items.append(replace(item, seq=seq))
        up.retries = 0
        if len(up.items) < up.count:
            self._request(up)
            return
        self._upload = None
        self._replace(mtype, up.items)
        self._last_done = (src, mtype, seq)
        self._ack(src, mtype, ACCEPTED)

    def _replace(self, mtype: int, items: list[MissionItem]) -> None:
        self.plans[mtype] = list(items)
        self.plan_ids[mtype] = (self.plan_ids[mtype] + 1) & 0x7FFFFFFF or 1
        self._on_changed(mtype)

    # -- download ------------------------------------------------------------------------
    def _serve_item(self, src: tuple[int, int], mtype: int, seq: int, *, integer: bool) -> None:
        plan = self.plans.get(mtype)
        if plan is None or not 0 <= seq < len(plan):
            self._ack(src, mtype, INVALID_SEQUENCE)
            return
        it = plan[seq]
        common = dict(target_system=src[0], target_component=src[1], seq=seq, frame=it.frame,
                      command=it.command, current=it.current, autocontinue=it.autocontinue,
                      param1=it.param1, param2=it.param2, param3=it.param3, param4=it.param4,
                      z=it.z, mission_type=mtype)
        if integer:
            self._send("mission_item_int", x=it.x, y=it.y, **common)
        else:
            scale = 1e-7 if it.frame in GLOBAL_FRAMES else 1e-4
            self._send("mission_item", x=it.x * scale, y=it.y * scale, **common)

    def _ack(self, dst: tuple[int, int], mtype: int, result: int) -> None:
        self._send("mission_ack", target_system=dst[0], target_component=dst[1], type=result,
                   mission_type=mtype)
