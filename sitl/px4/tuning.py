"""PX4's parameters behind the shared flight tuning (sitl.vehicle.flight.tuning): each key is
the PX4 parameter PX4's own module reads for it (mc_pos_control, navigator, commander,
land_detector, geofence), already in SI units."""

from __future__ import annotations

from sitl.vehicle.flight.tuning import TuningSources

PX4_TUNING: TuningSources = {
    "cruise_speed_m_s": lambda p: p["MPC_XY_CRUISE"],
    "max_horizontal_speed_m_s": lambda p: p["MPC_XY_VEL_MAX"],
    "up_speed_m_s": lambda p: p["MPC_Z_VEL_MAX_UP"],
    "down_speed_m_s": lambda p: p["MPC_Z_VEL_MAX_DN"],
    "takeoff_speed_m_s": lambda p: p["MPC_TKO_SPEED"],
    "land_speed_m_s": lambda p: p["MPC_LAND_SPEED"],
    "horizontal_accel_m_s2": lambda p: p["MPC_ACC_HOR"],
    "tilt_max_deg": lambda p: p["MPC_TILTMAX_AIR"],
    "acceptance_radius_m": lambda p: p["NAV_ACC_RAD"],
    "altitude_acceptance_m": lambda p: p["NAV_MC_ALT_RAD"],
    "takeoff_alt_m": lambda p: p["MIS_TAKEOFF_ALT"],
    "rtl_alt_m": lambda p: p["RTL_RETURN_ALT"],
    "disarm_landed_s": lambda p: p["COM_DISARM_LAND"],
    "disarm_preflight_s": lambda p: p["COM_DISARM_PRFLT"],
    "fence_action": lambda p: p["GF_ACTION"],      # GF_ACTION numbers are the FENCE_* codes
    "fence_max_horizontal_m": lambda p: p["GF_MAX_HOR_DIST"],
    "fence_max_vertical_m": lambda p: p["GF_MAX_VER_DIST"],
    "failsafe_hold_s": lambda p: p.get("COM_FAIL_ACT_T", 0.0),
    "battery_capacity_mah": lambda p: p["BAT1_CAPACITY"],
}
