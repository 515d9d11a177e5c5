"""PX4 behaviour: custom_mode = (sub_mode << 24) | (main_mode << 16), OFFBOARD for
streamed setpoints, take-off via MIS_TAKEOFF_ALT and NAV_TAKEOFF, home kept outside the
mission (HOME_POSITION), unset command params sent as NaN."""

from __future__ import annotations

import math

from mavplan.errors import LinkError
from mavplan.link._mavlink import mavlink
from mavplan.link.autopilot import Autopilot, FlightMode, LimitParam
from mavplan.link.commands import CommandError
from mavplan.link.params import set_param

MAIN_MANUAL, MAIN_ALTCTL, MAIN_POSCTL, MAIN_AUTO = 1, 2, 3, 4
MAIN_ACRO, MAIN_OFFBOARD, MAIN_STABILIZED, MAIN_RATTITUDE = 5, 6, 7, 8
SUB_READY, SUB_TAKEOFF, SUB_LOITER, SUB_MISSION = 1, 2, 3, 4
SUB_RTL, SUB_LAND, SUB_RTGS, SUB_FOLLOW_TARGET = 5, 6, 7, 8

_MAIN_NAMES = {MAIN_MANUAL: "MANUAL", MAIN_ALTCTL: "ALTCTL", MAIN_POSCTL: "POSCTL",
               MAIN_AUTO: "AUTO", MAIN_ACRO: "ACRO", MAIN_OFFBOARD: "OFFBOARD",
               MAIN_STABILIZED: "STABILIZED", MAIN_RATTITUDE: "RATTITUDE"}
_SUB_NAMES = {SUB_READY: "READY", SUB_TAKEOFF: "TAKEOFF", SUB_LOITER: "LOITER",
              SUB_MISSION: "MISSION", SUB_RTL: "RTL", SUB_LAND: "LAND", SUB_RTGS: "RTGS",
              SUB_FOLLOW_TARGET: "FOLLOW_TARGET"}

# FlightMode ↔ (main_mode, sub_mode); sub_mode 0 for the non-AUTO modes.
MODES: dict[FlightMode, tuple[int, int]] = {
    FlightMode.MANUAL: (MAIN_MANUAL, 0),
    FlightMode.ALTCTL: (MAIN_ALTCTL, 0),
    FlightMode.POSCTL: (MAIN_POSCTL, 0),
    FlightMode.ACRO: (MAIN_ACRO, 0),
    FlightMode.OFFBOARD: (MAIN_OFFBOARD, 0),
    FlightMode.STABILIZED: (MAIN_STABILIZED, 0),
    FlightMode.READY: (MAIN_AUTO, SUB_READY),
    FlightMode.TAKEOFF: (MAIN_AUTO, SUB_TAKEOFF),
    FlightMode.HOLD: (MAIN_AUTO, SUB_LOITER),
    FlightMode.MISSION: (MAIN_AUTO, SUB_MISSION),
    FlightMode.RTL: (MAIN_AUTO, SUB_RTL),
    FlightMode.LAND: (MAIN_AUTO, SUB_LAND),
    FlightMode.FOLLOW: (MAIN_AUTO, SUB_FOLLOW_TARGET),
}
_DECODE = {value: mode for mode, value in MODES.items()}


def custom_mode(main_mode: int, sub_mode: int = 0) -> int:
    """HEARTBEAT.custom_mode for a PX4 mode, e.g. OFFBOARD (6, 0) → 393216."""
    return (sub_mode << 24) | (main_mode << 16)


def split_custom_mode(value: int) -> tuple[int, int]:
    """(main_mode, sub_mode) of a PX4 custom_mode."""
    return (value >> 16) & 0xFF, (value >> 24) & 0xFF


class Px4(Autopilot):
    name = "PX4"
    unset_param_value = math.nan
    offboard_mode = FlightMode.OFFBOARD
    home_is_mission_item0 = False
    # PX4 offboard: position, velocity, acceleration, pos+vel, pos+vel+acc (offboard.md).
    setpoint_combinations = frozenset({(True, False, False), (False, True, False),
                                       (False, False, True), (True, True, False),
                                       (True, True, True)})
    setpoint_timeout_param = "COM_OF_LOSS_T"   # then COM_OBL_ACT (offboard-loss failsafe)
    # The multicopter position controller's limits, SI already (PX4 parameter reference,
    # mc_pos_control; defaults MPC_XY_VEL_MAX 12 m/s, MPC_Z_VEL_MAX_UP 3 m/s,
    # MPC_Z_VEL_MAX_DN 1.5 m/s, MPC_ACC_HOR 3 m/s², MPC_TILTMAX_AIR 45°). Offboard velocity
    # setpoints are clipped at the MPC_*_VEL_MAX and the attitude at MPC_TILTMAX_AIR;
    # MPC_ACC_HOR is the horizontal acceleration its own trajectories use.
    follow_limit_params = (LimitParam("horizontal_speed_m_s", "MPC_XY_VEL_MAX"),
                           LimitParam("up_speed_m_s", "MPC_Z_VEL_MAX_UP"),
                           LimitParam("down_speed_m_s", "MPC_Z_VEL_MAX_DN"),
                           LimitParam("horizontal_acceleration_m_s2", "MPC_ACC_HOR"),
                           LimitParam("tilt_deg", "MPC_TILTMAX_AIR"))

    def decode_mode(self, base_mode: int, custom_mode: int) -> FlightMode:
        main, sub = split_custom_mode(custom_mode)
        if main != MAIN_AUTO:
            sub = 0
        return _DECODE.get((main, sub), FlightMode.UNKNOWN)

    def mode_name(self, base_mode: int, custom_mode: int) -> str:
        main, sub = split_custom_mode(custom_mode)
        name = _MAIN_NAMES.get(main, f"main {main}")
        if main == MAIN_AUTO:
            name += "." + _SUB_NAMES.get(sub, f"sub {sub}")
        return name

    def mode_command_params(self, mode: FlightMode) -> tuple[float, float]:
        if mode not in MODES:
            raise LinkError(f"PX4 has no flight mode {mode.value}")
        main, sub = MODES[mode]
        return float(main), float(sub)

    def takeoff(self, altitude_m: float) -> None:
        """MIS_TAKEOFF_ALT ← altitude, arm, NAV_TAKEOFF with unset params (PX4 then climbs
        to MIS_TAKEOFF_ALT above home in AUTO.TAKEOFF). A vehicle without the parameter
        gets NAV_TAKEOFF with p7 = home AMSL altitude + `altitude_m` instead."""
        params: tuple[float | None, ...] = ()
        try:
            set_param(self.vehicle, "MIS_TAKEOFF_ALT", altitude_m, retries=1)
        except LinkError as error:
            home_alt_m = self._home_altitude_m()
            if home_alt_m is None:
                raise LinkError(f"take-off: {error}, and no HOME_POSITION or "
                                f"GLOBAL_POSITION_INT to give an absolute altitude") from None
            params = (None, None, None, None, None, None, home_alt_m + altitude_m)
        if not self.is_armed():
            self.arm()
        try:
            self.commands.long(mavlink.MAV_CMD_NAV_TAKEOFF, params)
        except CommandError:
            raise
        except LinkError:   # every ACK lost: the HEARTBEAT says whether it took
            if self.current_mode() is not FlightMode.TAKEOFF:
                raise
        # PX4 disarms COM_DISARM_PRFLT s after arming without a take-off, yet accepts
        # NAV_TAKEOFF while disarmed and then waits on the ground. When a lossy link delayed
        # the command that long, arm again: armed in AUTO.TAKEOFF, PX4 climbs.
        try:
            self.vehicle.wait_message("HEARTBEAT", timeout_s=1.5)   # one sent after the ACK
        except LinkError:
            return
        if not self.is_armed():
            self.arm()

    def _home_altitude_m(self) -> float | None:
        """Home altitude AMSL (m) from HOME_POSITION, else GLOBAL_POSITION_INT."""
        home = self.vehicle.latest("HOME_POSITION")
        if home is not None:
            return home.altitude / 1000.0
        position = self.vehicle.latest("GLOBAL_POSITION_INT")
        if position is not None:
            return (position.alt - position.relative_alt) / 1000.0
        return None
