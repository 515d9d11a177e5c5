"""A scripted MAVLink vehicle on loopback UDP for link tests (pymavlink only).

It listens on 127.0.0.1:<port> (a GCS connects with udpout://127.0.0.1:<port>), sends
HEARTBEAT at 4 Hz and HOME_POSITION at 20 Hz once a GCS has spoken, and implements:
- commands: DO_SET_MODE, COMPONENT_ARM_DISARM, NAV_TAKEOFF, plus `command_script`
  entries (command id → list of (result, progress) ACKs to send, "drop" to ignore one
  send) for protocol tests;
- PARAM_SET / PARAM_REQUEST_READ → PARAM_VALUE;
- the mission protocol for every mission_type, with vehicle-side re-requests every
  `rerequest_s`, optionally answering with legacy MISSION_REQUEST, and (ArduPilot
  flavour) home written into mission item 0 on download;
- with `only_own_target`, messages addressed to another system id are ignored (several
  vehicles on one link).
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field
from typing import Any

from pymavlink import mavutil

from mavplan.link._mavlink import mavlink, use_mavlink2

PX4, ARDUPILOT = mavlink.MAV_AUTOPILOT_PX4, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA


@dataclass
class Upload:
    mission_type: int
    count: int
    items: dict[int, Any] = field(default_factory=dict)
    next_seq: int = 0
    last_request: float = 0.0
    started: float = 0.0


class ScriptedVehicle:
    def __init__(self, autopilot: int = PX4, *, system_id: int = 1, rerequest_s: float = 0.25,
                 legacy_requests: bool = False, home: tuple[float, float, float] =
                 (47.397742, 8.545594, 488.0), signing_key: bytes | None = None,
                 only_own_target: bool = False) -> None:
        self.autopilot = autopilot
        self.system_id = system_id
        # like a real autopilot on a shared link: ignore messages addressed to another system
        self.only_own_target = only_own_target
        self.conn = use_mavlink2(mavutil.mavlink_connection(
            "udpin:127.0.0.1:0", source_system=system_id, source_component=1))
        if signing_key is not None:
            self.conn.setup_signing(signing_key, sign_outgoing=True, link_id=7)
        self.port = self.conn.port.getsockname()[1]
        self.rerequest_s = rerequest_s
        self.legacy_requests = legacy_requests
        self.home = home
        self.armed = False
        self.custom_mode = (4 << 16) | (3 << 24) if autopilot == PX4 else 0
        self.params: dict[str, float] = {"MIS_TAKEOFF_ALT": 2.5}
        self.params_supported = True
        self.command_script: dict[int, list[Any]] = {}
        self.commands_received: list[Any] = []
        self.received_types: list[str] = []
        self.missions: dict[int, list[Any]] = {0: [], 1: [], 2: []}
        self.upload: Upload | None = None
        self.upload_results: list[int] = []
        self.gcs_seen = threading.Event()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True, name="scripted-vehicle")

    @property
    def url(self) -> str:
        return f"udpout://127.0.0.1:{self.port}"

    def __enter__(self) -> "ScriptedVehicle":
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
        self.conn.close()

    # ------------------------------------------------------------------
    def _send(self, message: Any) -> None:
        self.conn.mav.send(message)

    def _heartbeat(self) -> None:
        base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (128 if self.armed else 0)
        self._send(self.conn.mav.heartbeat_encode(mavlink.MAV_TYPE_QUADROTOR, self.autopilot,
                                                  base, self.custom_mode,
                                                  mavlink.MAV_STATE_STANDBY))

    def _run(self) -> None:
        next_heartbeat = next_home = 0.0
        while not self._stop.is_set():
            now = time.monotonic()
            if self.gcs_seen.is_set() and now >= next_heartbeat:
                self._heartbeat()
                next_heartbeat = now + 0.25
            if self.gcs_seen.is_set() and now >= next_home:
                lat, lon, alt = self.home
                self._send(self.conn.mav.home_position_encode(
                    int(lat * 1e7), int(lon * 1e7), int(alt * 1000), 0, 0, 0, [1, 0, 0, 0],
                    0, 0, 0))
                next_home = now + 0.05
            self._upload_tick(now)
            message = self.conn.recv_msg()
            if message is None:
                self.conn.select(0.01)
                continue
            if message.get_type() == "BAD_DATA":
                continue
            if self.only_own_target and getattr(message, "target_system", 0) not in (
                    0, self.system_id):
                continue
            self.gcs_seen.set()
            self.received_types.append(message.get_type())
            handler = getattr(self, "_on_" + message.get_type().lower(), None)
            if handler is not None:
                handler(message)

    def _ack(self, message: Any, result: int, progress: int = 0) -> None:
        self._send(self.conn.mav.command_ack_encode(
            message.command, result, progress, 0, message.get_srcSystem(),
            message.get_srcComponent()))

    def _on_command_long(self, message: Any) -> None:
        self.commands_received.append(message)
        script = self.command_script.get(message.command)
        if script:
            step = script.pop(0)
            if step == "drop":
                return
            for result, progress in step:
                self._ack(message, result, progress)
            return
        if message.command == mavlink.MAV_CMD_DO_SET_MODE:
            if self.autopilot == PX4:
                self.custom_mode = (int(message.param3) << 24) | (int(message.param2) << 16)
            else:
                self.custom_mode = int(message.param2)
        elif message.command == mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
            self.armed = message.param1 == 1
        self._ack(message, mavlink.MAV_RESULT_ACCEPTED)
        self._heartbeat()

    _on_command_int = _on_command_long

    def _param_value(self, name: str) -> None:
        self._send(self.conn.mav.param_value_encode(name.encode(), self.params[name],
                                                    mavlink.MAV_PARAM_TYPE_REAL32,
                                                    len(self.params), 0))

    def _on_param_set(self, message: Any) -> None:
        if not self.params_supported:
            return
        self.params[message.param_id] = message.param_value
        self._param_value(message.param_id)

    def _on_param_request_read(self, message: Any) -> None:
        if message.param_id in self.params:
            self._param_value(message.param_id)

    # ----------------------------------------------------- mission protocol
    def _request(self, seq: int, mission_type: int) -> None:
        target = (255, 190)
        if self.legacy_requests:
            msg = self.conn.mav.mission_request_encode(*target, seq, mission_type)
        else:
            msg = self.conn.mav.mission_request_int_encode(*target, seq, mission_type)
        self._send(msg)

    def _mission_ack(self, result: int, mission_type: int) -> None:
        self._send(self.conn.mav.mission_ack_encode(255, 190, result, mission_type))

    def _on_mission_count(self, message: Any) -> None:
        now = time.monotonic()
        if message.count == 0:
            self.missions[message.mission_type] = []
            self._mission_ack(mavlink.MAV_MISSION_ACCEPTED, message.mission_type)
            return
        if self.upload is None or self.upload.next_seq == 0:
            self.upload = Upload(message.mission_type, message.count, started=now)
        self._request(self.upload.next_seq, message.mission_type)
        self.upload.last_request = now

    def _on_mission_item_int(self, message: Any) -> None:
        upload = self.upload
        if upload is None:
            # The last item again after completion: the ACK was lost, send it again (PX4).
            done = self.missions[message.mission_type]
            if done and message.seq == len(done) - 1:
                self._mission_ack(mavlink.MAV_MISSION_ACCEPTED, message.mission_type)
            return
        if message.seq == upload.next_seq:
            upload.items[message.seq] = message
            upload.next_seq += 1
        if upload.next_seq == upload.count:
            self.missions[upload.mission_type] = [upload.items[i] for i in range(upload.count)]
            self._mission_ack(mavlink.MAV_MISSION_ACCEPTED, upload.mission_type)
            self.upload_results.append(mavlink.MAV_MISSION_ACCEPTED)
            self.upload = None
            return
        self._request(upload.next_seq, upload.mission_type)
        upload.last_request = time.monotonic()

    def _upload_tick(self, now: float) -> None:
        upload = self.upload
        if upload is None or now - upload.last_request < self.rerequest_s:
            return
        if now - upload.started > 30.0:
            self.upload = None
            return
        self._request(upload.next_seq, upload.mission_type)
        upload.last_request = now

    def _on_mission_request_list(self, message: Any) -> None:
        self._send(self.conn.mav.mission_count_encode(255, 190,
                                                      len(self.missions[message.mission_type]),
                                                      message.mission_type))

    def _stored_item(self, seq: int, mission_type: int) -> Any:
        item = self.missions[mission_type][seq]
        if self.autopilot == ARDUPILOT and mission_type == 0 and seq == 0:
            lat, lon, alt = self.home
            return self.conn.mav.mission_item_int_encode(
                255, 190, 0, 0, 16, 0, 1, 0, 0, 0, 0, int(lat * 1e7), int(lon * 1e7), alt, 0)
        return self.conn.mav.mission_item_int_encode(
            255, 190, seq, item.frame, item.command, item.current, item.autocontinue,
            item.param1, item.param2, item.param3, item.param4, item.x, item.y, item.z,
            mission_type)

    def _on_mission_request_int(self, message: Any) -> None:
        if message.seq < len(self.missions[message.mission_type]):
            self._send(self._stored_item(message.seq, message.mission_type))

    def _on_mission_clear_all(self, message: Any) -> None:
        self.missions[message.mission_type] = []
        self._mission_ack(mavlink.MAV_MISSION_ACCEPTED, message.mission_type)
