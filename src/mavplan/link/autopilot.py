"""What every autopilot offers, and which implementation a vehicle gets.

PX4/ArduPilot differences live in px4.py and ardupilot.py; code elsewhere talks to an
`Autopilot` (a vehicle's `vehicle.autopilot`) in terms of the portable `FlightMode`.
Which one a vehicle gets is personality.py's choice, made once per Vehicle.
"""

from __future__ import annotations

import math
from enum import Enum
from typing import TYPE_CHECKING, Any, NamedTuple

from mavplan.errors import LinkError
from mavplan.link._mavlink import mavlink

if TYPE_CHECKING:
    from mavplan.link.commands import CommandSender
    from mavplan.mission.model import GeodeticPoint, MissionItem


class FlightMode(str, Enum):
    """Portable flight modes (MAVSDK's names). ArduPilot GUIDED is OFFBOARD here."""

    MANUAL = "manual"
    STABILIZED = "stabilized"
    ACRO = "acro"
    ALTCTL = "altctl"
    POSCTL = "posctl"
    OFFBOARD = "offboard"
    READY = "ready"
    TAKEOFF = "takeoff"
    HOLD = "hold"
    MISSION = "mission"
    RTL = "rtl"
    LAND = "land"
    FOLLOW = "follow"
    UNKNOWN = "unknown"


class LimitParam(NamedTuple):
    """A parameter capping what the vehicle follows: `quantity` (a plan_retime
    FOLLOW_QUANTITIES name, SI units) = parameter `name` × `to_si`."""

    quantity: str
    name: str
    to_si: float = 1.0


# SET_POSITION_TARGET_* type_mask ignore bits (common.xml POSITION_TARGET_TYPEMASK).
IGNORE_POSITION = 0x007
IGNORE_VELOCITY = 0x038
IGNORE_ACCELERATION = 0x1C0
FORCE_SETPOINT = 0x200
IGNORE_YAW = 0x400
IGNORE_YAW_RATE = 0x800


class Autopilot:
    """Base class; subclasses fill in the mode tables and the take-off sequence."""

    name = "generic"
    unset_param_value = math.nan          # value for "unset" command params
    offboard_mode = FlightMode.OFFBOARD   # the mode that follows streamed setpoints
    home_is_mission_item0 = False         # ArduPilot stores home as mission item 0
    # (position, velocity, acceleration) combinations the vehicle follows.
    setpoint_combinations: frozenset[tuple[bool, bool, bool]] = frozenset()
    # Parameter holding how long (s) the vehicle follows a setpoint stream that stopped.
    setpoint_timeout_param: str | None = None
    # Parameters capping what the vehicle follows; of several for one quantity the first
    # the vehicle has counts (firmware versions rename them).
    follow_limit_params: tuple[LimitParam, ...] = ()

    def __init__(self, vehicle: Any, commands: "CommandSender | None" = None) -> None:
        """`vehicle`: the link.vehicle.Vehicle this talks to; `commands` the sender to use
        (default: a CommandSender with its defaults)."""
        from mavplan.link.commands import CommandSender
        self.vehicle = vehicle
        self.commands = commands or CommandSender(vehicle)

    def request_telemetry(self) -> None:
        """Ask the vehicle for the telemetry a flight reads, where it sends nothing unasked
        (called when the vehicle is first heard, and again while preflight still waits)."""

    def with_commands(self, commands: "CommandSender") -> "Autopilot":
        """The same personality for the same vehicle, sending through `commands` (e.g.
        shorter timeouts, or a sender that stops once a setpoint stream has ended)."""
        return type(self)(self.vehicle, commands)

    # ---------------------------------------------------------------- modes
    def decode_mode(self, base_mode: int, custom_mode: int) -> FlightMode:
        raise NotImplementedError

    def mode_name(self, base_mode: int, custom_mode: int) -> str:
        """The autopilot's own name for the mode, e.g. 'AUTO.LOITER' or 'GUIDED'."""
        raise NotImplementedError

    def mode_command_params(self, mode: FlightMode) -> tuple[float, float]:
        """DO_SET_MODE (param2, param3) selecting `mode`; LinkError if it has none."""
        raise NotImplementedError

    def current_mode(self) -> FlightMode:
        heartbeat = self.vehicle.heartbeat
        if not heartbeat.base_mode & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return FlightMode.UNKNOWN
        return self.decode_mode(heartbeat.base_mode, heartbeat.custom_mode)

    def is_armed(self) -> bool:
        return bool(self.vehicle.heartbeat.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)

    def set_mode(self, mode: FlightMode, *, timeout_s: float = 3.0) -> None:
        """DO_SET_MODE, then wait until the vehicle's HEARTBEAT shows `mode`."""
        p2, p3 = self.mode_command_params(mode)
        base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        if self.is_armed():
            base |= mavlink.MAV_MODE_FLAG_SAFETY_ARMED
        self._command_then(mavlink.MAV_CMD_DO_SET_MODE, (base, p2, p3),
                           lambda: self.current_mode() == mode, timeout_s, f"mode {mode.value}")

    def _command_then(self, command: int, params: tuple[float, ...], done: Any,
                      timeout_s: float, what: str) -> None:
        """Send a command, then wait until the HEARTBEAT shows `done()`. On a lossy link
        every ACK can be lost although the command took effect: the HEARTBEAT has the last
        word then (a refusal the vehicle did send is still an error)."""
        from mavplan.link.commands import CommandError
        try:
            self.commands.long(command, params)
        except CommandError:
            raise
        except LinkError:
            if not done():
                raise
            return
        self._wait_heartbeat(done, timeout_s, what)

    # ------------------------------------------------------- arming, flight
    def arm(self, *, force: bool = False, timeout_s: float = 3.0) -> None:
        """Arm (force skips pre-arm checks) and wait for the armed flag."""
        self._command_then(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, (1, 21196 if force else 0),
                           self.is_armed, timeout_s, "armed")

    def disarm(self, *, force: bool = False, timeout_s: float = 3.0) -> None:
        self._command_then(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, (0, 21196 if force else 0),
                           lambda: not self.is_armed(), timeout_s, "disarmed")

    def takeoff(self, altitude_m: float) -> None:
        """Arm and climb to `altitude_m` above home (returns once the command is accepted;
        watch the altitude to know it got there)."""
        raise NotImplementedError

    def start_offboard(self, *, timeout_s: float = 3.0) -> None:
        """Switch to the setpoint-following mode. Stream setpoints (≥ 2 Hz) for about 1 s
        before calling this, and keep streaming: both autopilots leave it otherwise."""
        self.set_mode(self.offboard_mode, timeout_s=timeout_s)

    def hold(self, *, timeout_s: float = 3.0) -> None:
        self.set_mode(FlightMode.HOLD, timeout_s=timeout_s)

    def land(self, *, timeout_s: float = 3.0) -> None:
        self.set_mode(FlightMode.LAND, timeout_s=timeout_s)

    def return_to_launch(self, *, timeout_s: float = 3.0) -> None:
        self.set_mode(FlightMode.RTL, timeout_s=timeout_s)

    def start_mission(self, *, timeout_s: float = 3.0) -> None:
        self.set_mode(FlightMode.MISSION, timeout_s=timeout_s)

    # ------------------------------------------------------------- setpoints
    def setpoint_type_mask(self, *, position: bool, velocity: bool, acceleration: bool,
                           yaw: bool, yaw_rate: bool = False) -> int:
        """type_mask for SET_POSITION_TARGET_LOCAL_NED (frame LOCAL_NED) using the given
        fields; ValueError for a combination this autopilot does not follow."""
        if (position, velocity, acceleration) not in self.setpoint_combinations:
            raise ValueError(f"{self.name} does not follow setpoints with position={position}, "
                             f"velocity={velocity}, acceleration={acceleration}")
        mask = 0
        mask |= 0 if position else IGNORE_POSITION
        mask |= 0 if velocity else IGNORE_VELOCITY
        mask |= 0 if acceleration else IGNORE_ACCELERATION
        mask |= 0 if yaw else IGNORE_YAW
        mask |= 0 if yaw_rate else IGNORE_YAW_RATE
        return mask

    # -------------------------------------------------------------- missions
    def mission_items_for_upload(self, items: "list[MissionItem]",
                                 home: "GeodeticPoint | None") -> "list[MissionItem]":
        """The items as the vehicle stores them (seq renumbered from 0)."""
        from dataclasses import replace
        return [replace(item, seq=index) for index, item in enumerate(items)]

    def mission_items_from_download(self, items: "list[MissionItem]"
                                    ) -> "tuple[MissionItem | None, list[MissionItem]]":
        """(home item if the vehicle stores one, the mission items renumbered from 0)."""
        return None, items

    # -------------------------------------------------------------- helpers
    def _wait_heartbeat(self, done: Any, timeout_s: float, what: str) -> None:
        now_s = self.vehicle.flight_clock.now_s
        deadline = now_s() + timeout_s
        with self.vehicle.subscribe("HEARTBEAT") as heartbeats:
            while not done():
                remaining = deadline - now_s()
                if remaining <= 0:
                    hb = self.vehicle.heartbeat
                    raise LinkError(f"vehicle accepted the command but its HEARTBEAT did not "
                                    f"show {what} within {timeout_s:g} s (mode "
                                    f"{self.mode_name(hb.base_mode, hb.custom_mode)})")
                try:
                    heartbeats.get(remaining)
                except LinkError:
                    continue
