"""What PX4 says about its geofence (the engine is shared: sitl.vehicle.flight.geofence).

Sources (PX4/PX4-Autopilot):
- src/modules/commander/HealthAndArmingChecks/checks/geofenceCheck.cpp: while GF_ACTION ≠ 0 a
  breach is an arming failure and is reported (MAV_SEVERITY_CRITICAL) as "Geofence: exceeding
  maximum distance to Home", "Geofence: exceeding maximum altitude above Home" or "Geofence:
  approaching or outside geofence" whenever the set of triggers changes.
- src/modules/navigator/geofence.cpp `_updateFence`: "Geofence invalid, doesn't contain Home
  position" / "... current vehicle position".
- src/modules/commander/failsafe/framework.cpp: Hold, RTL and Land send "Failsafe activated\\t"
  (critical; the tab marks text also sent as an event); Return and Land first hold for
  COM_FAIL_ACT_T s with "Failsafe activated: entering Hold for N seconds\\t"; Warning sends only
  the health report above.
- src/modules/navigator/geofence_params.yaml: GF_ACTION 0 None, 1 Warning, 2 Hold mode,
  3 Return mode, 4 Terminate, 5 Land mode (the shared engine's FENCE_* codes, one to one).

Leaving OFFBOARD for the failsafe mode means the ground station's setpoints no longer move the
vehicle (the autopilot ignores them outside OFFBOARD) until it switches back.
"""

from __future__ import annotations

from sitl.vehicle.flight.geofence import SEVERITY_CRITICAL, Breach, FenceWording

MAX_DISTANCE_TEXT = "Geofence: exceeding maximum distance to Home"
MAX_ALTITUDE_TEXT = "Geofence: exceeding maximum altitude above Home"
FENCE_TEXT = "Geofence: approaching or outside geofence"
FAILSAFE_TEXT = "Failsafe activated\t"
NO_HOME_TEXT = "Geofence invalid, doesn't contain Home position\t"
NO_VEHICLE_TEXT = "Geofence invalid, doesn't contain current vehicle position\t"


def health_messages(triggers: Breach) -> list[str]:
    """The health report's lines for `triggers`, in geofenceCheck.cpp's order."""
    return [text for flag, text in ((triggers.max_distance, MAX_DISTANCE_TEXT),
                                    (triggers.max_altitude, MAX_ALTITUDE_TEXT),
                                    (triggers.fence, FENCE_TEXT)) if flag]


PX4_WORDING = FenceWording(
    breach_lines=lambda triggers, landed: [(SEVERITY_CRITICAL, t) for t in health_messages(triggers)],
    arming_text=lambda triggers: (health_messages(triggers) or [""])[0],
    failsafe_text=FAILSAFE_TEXT,
    hold_first_text=lambda seconds: f"Failsafe activated: entering Hold for {seconds} seconds\t",
    no_home_text=NO_HOME_TEXT,
    no_vehicle_text=NO_VEHICLE_TEXT)
