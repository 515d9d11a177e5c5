"""PX4's common parameter set (v1.14/v1.15 multicopter SITL defaults), beyond those the
simulated autopilot reads.

Ground stations and MAVSDK's plugins read and set these (SYS_FAILURE_EN, the COM_* arming and
failsafe options, the MPC_* limits, CAL_* device ids, ...); the simulator stores them so that a
client sees the same names, types and defaults as on PX4. Values from PX4's parameter
reference; name -> (default, MAV_PARAM_TYPE: 6 INT32, 9 REAL32).
"""

from __future__ import annotations

I, F = 6, 9

_BAT = {"BAT_LOW_THR": (0.15, F), "BAT_CRIT_THR": (0.07, F), "BAT_EMERGEN_THR": (0.05, F),
        "BAT1_SOURCE": (0, I), "BAT1_R_INTERNAL": (-1.0, F), "BAT1_I_CHANNEL": (-1, I),
        "BAT1_V_CHANNEL": (-1, I), "BAT1_V_DIV": (-1.0, F), "BAT1_A_PER_V": (-1.0, F),
        "BAT_AVRG_CURRENT": (15.0, F)}

_CAL: dict[str, tuple[float, int]] = {
    "CAL_ACC0_ID": (1310988, I), "CAL_GYRO0_ID": (1310988, I), "CAL_MAG0_ID": (197388, I),
    "CAL_BARO0_ID": (6620172, I), "CAL_ACC0_PRIO": (-1, I), "CAL_GYRO0_PRIO": (-1, I),
    "CAL_MAG0_PRIO": (-1, I), "CAL_BARO0_PRIO": (-1, I), "CAL_MAG0_ROT": (-1, I),
    "CAL_MAG1_ID": (0, I), "CAL_MAG1_ROT": (-1, I), "CAL_MAG2_ID": (0, I), "CAL_MAG2_ROT": (-1, I),
    "CAL_MAG3_ID": (0, I), "CAL_MAG3_ROT": (-1, I), "CAL_MAG_SIDES": (63, I),
    "CAL_MAG_COMP_TYP": (0, I), "CAL_AIR_CMODEL": (0, I), "CAL_BARO0_OFF": (0.0, F),
}
for _sensor in ("ACC0", "GYRO0", "MAG0"):
    for _axis in "XYZ":
        _CAL[f"CAL_{_sensor}_{_axis}OFF"] = (0.0, F)
        if _sensor != "GYRO0":
            _CAL[f"CAL_{_sensor}_{_axis}SCALE"] = (1.0, F)

_COM = {
    "COM_ARM_IMU_ACC": (0.7, F), "COM_ARM_IMU_GYR": (0.25, F), "COM_ARM_MAG_ANG": (60, I),
    "COM_ARM_MAG_STR": (2, I), "COM_ARM_MIS_REQ": (0, I), "COM_ARM_SWISBTN": (0, I),
    "COM_ARM_CHK_ESCS": (0, I), "COM_ARM_AUTH_REQ": (0, I), "COM_ARM_HFLT_CHK": (1, I),
    "COM_ARM_ODID": (0, I), "COM_ARM_SDCARD": (1, I), "COM_ARMABLE": (1, I),
    "COM_CPU_MAX": (95.0, F), "COM_RAM_MAX": (95.0, F), "COM_DL_LOSS_T": (10, I),
    "COM_DLL_EXCEPT": (0, I), "COM_EF_THROT": (0.5, F), "COM_EF_C2T": (5.0, F),
    "COM_EF_TIME": (10.0, F), "COM_FLIGHT_UUID": (0, I), "COM_FLTT_LOW_ACT": (3, I),
    "COM_FORCE_SAFETY": (0, I), "COM_HLDL_LOSS_T": (120, I), "COM_HLDL_REG_T": (0, I),
    "COM_HOME_EN": (1, I), "COM_HOME_IN_AIR": (0, I), "COM_IMB_PROP_ACT": (0, I),
    "COM_KILL_DISARM": (5.0, F), "COM_LKDOWN_TKO": (3.0, F), "COM_LOW_BAT_ACT": (0, I),
    "COM_MOT_TEST_EN": (1, I), "COM_OBC_LOSS_T": (5.0, F), "COM_OBS_AVOID": (0, I),
    "COM_ACT_FAIL_ACT": (0, I), "COM_PARACHUTE": (0, I), "COM_POSCTL_NAVL": (0, I),
    "COM_POS_FS_DELAY": (1, I), "COM_POS_FS_EPH": (5.0, F), "COM_POWER_COUNT": (1, I),
    "COM_PREARM_MODE": (0, I), "COM_QC_ACT": (0, I), "COM_RCL_EXCEPT": (0, I),
    "COM_RC_ARM_HYST": (1000, I), "COM_RC_LOSS_T": (0.5, F), "COM_RC_OVERRIDE": (1, I),
    "COM_RC_STICK_OV": (30.0, F), "COM_SPOOLUP_TIME": (1.0, F), "COM_TAKEOFF_ACT": (0, I),
    "COM_VEL_FS_EVH": (1.0, F), "COM_WIND_MAX": (-1.0, F), "COM_WIND_WARN": (-1.0, F),
    "COM_MODE_ARM_CHK": (0, I), "COM_THROW_EN": (0, I),
    **{f"COM_FLTMODE{n}": (-1, I) for n in range(1, 7)},
}

_EKF2 = {
    "EKF2_EN": (1, I), "EKF2_NOAID_TOUT": (5000000, I), "EKF2_GPS_CTRL": (7, I),
    "EKF2_HGT_REF": (1, I), "EKF2_BARO_CTRL": (1, I),
    "EKF2_MAG_TYPE": (0, I), "EKF2_EV_CTRL": (15, I), "EKF2_RNG_CTRL": (1, I),
    "EKF2_GPS_DELAY": (110.0, F), "EKF2_BARO_NOISE": (3.5, F), "EKF2_REQ_EPH": (3.0, F),
    "EKF2_REQ_EPV": (5.0, F), "EKF2_REQ_NSATS": (6, I), "EKF2_REQ_GPS_H": (10.0, F),
    "EKF2_MULTI_IMU": (0, I), "EKF2_MULTI_MAG": (0, I), "EKF2_IMU_POS_X": (0.0, F),
    "EKF2_IMU_POS_Y": (0.0, F), "EKF2_IMU_POS_Z": (0.0, F), "EKF2_GPS_POS_X": (0.0, F),
    "EKF2_GPS_POS_Y": (0.0, F), "EKF2_GPS_POS_Z": (0.0, F),
}

_DETECT = {
    "FD_FAIL_P": (60, I), "FD_FAIL_R": (60, I), "FD_FAIL_P_TTRI": (0.3, F),
    "FD_FAIL_R_TTRI": (0.3, F), "FD_ESCS_EN": (1, I), "FD_EXT_ATS_EN": (0, I),
    "LNDMC_ALT_MAX": (-1.0, F), "LNDMC_ROT_MAX": (20.0, F), "LNDMC_XY_VEL_MAX": (1.5, F),
    "LNDMC_Z_VEL_MAX": (0.5, F), "LNDMC_TRIG_TIME": (1.0, F),
}

_FENCE = {"GF_ALTMODE": (0, I), "GF_COUNT": (-1, I), "GF_PREDICT": (1, I), "GF_SOURCE": (0, I)}

_SENSORS = {
    "IMU_GYRO_CUTOFF": (40.0, F), "IMU_DGYRO_CUTOFF": (30.0, F), "IMU_GYRO_RATEMAX": (400, I),
    "IMU_INTEG_RATE": (200, I), "IMU_ACCEL_CUTOFF": (30.0, F), "SENS_BOARD_ROT": (0, I),
    "SENS_BOARD_X_OFF": (0.0, F), "SENS_BOARD_Y_OFF": (0.0, F), "SENS_BOARD_Z_OFF": (0.0, F),
    "SENS_DPRES_OFF": (0.0, F), "SENS_IMU_MODE": (1, I), "SENS_MAG_MODE": (1, I),
    "SENS_BARO_QNH": (1013.25, F), "SENS_BARO_RATE": (20.0, F), "SENS_EXT_I2C_PRB": (1, I),
    "SENS_GPS_MASK": (0, I), "SENS_FLOW_ROT": (0, I), "GPS_1_CONFIG": (201, I),
    "GPS_1_PROTOCOL": (1, I), "GPS_1_GNSS": (0, I), "GPS_DUMP_COMM": (0, I),
    "GPS_UBX_DYNMODEL": (7, I), "GPS_YAW_OFFSET": (0.0, F),
}

_MAVLINK = {
    "MAV_0_CONFIG": (101, I), "MAV_0_MODE": (0, I), "MAV_0_RATE": (1200, I), "MAV_0_FORWARD": (1, I),
    "MAV_PROTO_VER": (0, I), "MAV_RADIO_ID": (0, I), "MAV_USEHILGPS": (0, I),
    "MAV_FWDEXTSP": (1, I), "MAV_HASH_CHK_EN": (1, I), "MAV_HB_FORW_EN": (1, I),
    "MAV_SIK_RADIO_ID": (0, I),
}

_MC = {
    "MC_ROLL_P": (6.5, F), "MC_PITCH_P": (6.5, F), "MC_YAW_P": (2.8, F), "MC_YAW_WEIGHT": (0.4, F),
    "MC_ROLLRATE_MAX": (220.0, F), "MC_PITCHRATE_MAX": (220.0, F), "MC_YAWRATE_MAX": (200.0, F),
    "MC_ACRO_R_MAX": (720.0, F), "MC_ACRO_P_MAX": (720.0, F), "MC_ACRO_Y_MAX": (540.0, F),
    "MC_ACRO_EXPO": (0.69, F), "MC_ACRO_EXPO_Y": (0.69, F), "MC_ACRO_SUPEXPO": (0.7, F),
    "MC_ACRO_SUPEXPOY": (0.7, F), "MC_AIRMODE": (0, I), "MC_BAT_SCALE_EN": (0, I),
    "MC_ORBIT_RAD_MAX": (1000.0, F), "MC_ORBIT_YAW_MOD": (0, I),
}
for _axis, (_p, _i, _d) in {"ROLL": (0.15, 0.2, 0.003), "PITCH": (0.15, 0.2, 0.003),
                            "YAW": (0.2, 0.1, 0.0)}.items():
    _MC.update({f"MC_{_axis}RATE_P": (_p, F), f"MC_{_axis}RATE_I": (_i, F),
                f"MC_{_axis}RATE_D": (_d, F), f"MC_{_axis}RATE_FF": (0.0, F),
                f"MC_{_axis}RATE_K": (1.0, F)})

_MIS = {"MIS_TKO_LAND_REQ": (0, I), "MIS_YAWMODE": (1, I), "MIS_YAW_ERR": (12.0, F),
        "MIS_MNT_YAW_CTL": (0, I), "MIS_LND_ABRT_ALT": (30, I)}

_MPC = {
    "MPC_ACC_DOWN_MAX": (3.0, F), "MPC_ACC_UP_MAX": (4.0, F), "MPC_ACC_HOR_MAX": (5.0, F),
    "MPC_JERK_AUTO": (4.0, F), "MPC_JERK_MAX": (8.0, F), "MPC_HOLD_DZ": (0.1, F),
    "MPC_HOLD_MAX_XY": (0.8, F), "MPC_HOLD_MAX_Z": (0.6, F), "MPC_LAND_ALT1": (10.0, F),
    "MPC_LAND_ALT2": (5.0, F), "MPC_LAND_ALT3": (1.0, F), "MPC_LAND_CRWL": (0.3, F),
    "MPC_LAND_RADIUS": (1000.0, F), "MPC_LAND_RC_HELP": (0, I), "MPC_MAN_TILT_MAX": (35.0, F),
    "MPC_MAN_Y_MAX": (150.0, F), "MPC_MAN_Y_TAU": (0.08, F), "MPC_POS_MODE": (4, I),
    "MPC_THR_HOVER": (0.5, F), "MPC_THR_MAX": (1.0, F), "MPC_THR_MIN": (0.12, F),
    "MPC_THR_CURVE": (0, I), "MPC_THR_XY_MARG": (0.3, F), "MPC_TILTMAX_LND": (12.0, F),
    "MPC_TKO_RAMP_T": (3.0, F), "MPC_USE_HTE": (1, I), "MPC_VEL_MANUAL": (10.0, F),
    "MPC_VEL_MAN_BACK": (-1.0, F), "MPC_VEL_MAN_SIDE": (-1.0, F), "MPC_VELD_LP": (5.0, F),
    "MPC_XY_ERR_MAX": (2.0, F), "MPC_XY_MAN_EXPO": (0.6, F), "MPC_XY_TRAJ_P": (0.5, F),
    "MPC_XY_VEL_D_ACC": (0.2, F), "MPC_XY_VEL_I_ACC": (0.4, F), "MPC_XY_VEL_P_ACC": (1.8, F),
    "MPC_YAWRAUTO_MAX": (45.0, F), "MPC_YAW_EXPO": (0.6, F), "MPC_YAW_MODE": (0, I),
    "MPC_Z_MAN_EXPO": (0.6, F), "MPC_Z_VEL_D_ACC": (0.0, F), "MPC_Z_VEL_I_ACC": (2.0, F),
    "MPC_Z_VEL_P_ACC": (4.0, F), "MPC_Z_V_AUTO_DN": (1.5, F), "MPC_Z_V_AUTO_UP": (3.0, F),
    "MPC_ALT_MODE": (0, I),
}

_NAV = {
    "NAV_DLL_ACT": (0, I), "NAV_RCL_ACT": (2, I), "NAV_FORCE_VT": (1, I), "NAV_FW_ALT_RAD": (5.0, F),
    "NAV_LOITER_RAD": (80.0, F), "NAV_TRAFF_AVOID": (1, I), "NAV_TRAFF_A_HOR": (500.0, F),
    "NAV_TRAFF_A_VER": (500.0, F), "NAV_MIN_LTR_ALT": (-1.0, F),
}

_RC: dict[str, tuple[float, int]] = {
    "RC_MAP_ROLL": (0, I), "RC_MAP_PITCH": (0, I), "RC_MAP_YAW": (0, I), "RC_MAP_THROTTLE": (0, I),
    "RC_MAP_FLTMODE": (0, I), "RC_MAP_KILL_SW": (0, I), "RC_MAP_RETURN_SW": (0, I),
    "RC_CHAN_CNT": (0, I),
}
for _ch in range(1, 9):
    _RC.update({f"RC{_ch}_MIN": (1000.0, F), f"RC{_ch}_MAX": (2000.0, F),
                f"RC{_ch}_TRIM": (1500.0, F), f"RC{_ch}_REV": (1.0, F), f"RC{_ch}_DZ": (10.0, F)})

_RTL = {
    "RTL_MIN_DIST": (10.0, F), "RTL_TYPE": (0, I), "RTL_CONE_ANG": (45, I), "RTL_PLD_MD": (0, I),
    "RTL_LOITER_RAD": (80.0, F), "RTL_HDG_MD": (0, I), "RTL_TIME_FACTOR": (1.1, F),
    "RTL_TIME_MARGIN": (100, I), "RTL_APPR_FORCE": (0, I),
}

_SYS = {
    "SYS_FAILURE_EN": (0, I), "SYS_AUTOCONFIG": (0, I), "SYS_BL_UPDATE": (0, I),
    "SYS_CAL_ACCEL": (0, I), "SYS_CAL_BARO": (0, I), "SYS_CAL_GYRO": (0, I), "SYS_CAL_TDEL": (24, I),
    "SYS_CAL_TMAX": (10, I), "SYS_CAL_TMIN": (5, I), "SYS_FAC_CAL_MODE": (0, I),
    "SYS_HAS_BARO": (1, I), "SYS_HAS_GPS": (1, I), "SYS_HAS_MAG": (1, I),
    "SYS_HAS_NUM_ASPD": (0, I), "SYS_HAS_NUM_DIST": (0, I), "SYS_MC_EST_GROUP": (2, I),
    "SYS_PARAM_VER": (1, I), "SYS_RGB_MAXBRT": (1.0, F), "SYS_STCK_EN": (1, I),
    "SYS_CTRL_ALLOC": (1, I), "SYS_DM_BACKEND": (0, I), "SYS_VEHICLE_RESP": (-0.4, F),
    "SDLOG_MODE": (0, I), "SDLOG_PROFILE": (1, I), "SDLOG_MISSION": (0, I), "SDLOG_BACKEND": (3, I),
    "SDLOG_DIRS_MAX": (0, I), "SDLOG_UTC_OFFSET": (0, I), "SDLOG_UUID": (1, I),
    "TRIG_MODE": (0, I), "UAVCAN_ENABLE": (0, I), "CA_AIRFRAME": (0, I), "CA_ROTOR_COUNT": (4, I),
    "THR_MDL_FAC": (0.0, F),
}

COMMON: dict[str, tuple[float, int]] = {
    **_BAT, **_CAL, **_COM, **_EKF2, **_DETECT, **_FENCE, **_SENSORS, **_MAVLINK, **_MC, **_MIS,
    **_MPC, **_NAV, **_RC, **_RTL, **_SYS,
}
