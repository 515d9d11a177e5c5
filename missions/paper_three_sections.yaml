# The paper's three-section flight over a campus: take-off section (gamma_1), main
# section (gamma_2) and return to the start (gamma_3). Home is PX4 SITL's default
# position, so `mavplan sitl` and a PX4 SITL fly it where it was planned.
# Local frame: metres from home, north_m / east_m, alt_m = height above home.
name: paper-three-sections
home: {lat_deg: 47.397742, lon_deg: 8.545594, alt_m: 488.0}
frame: local
waypoints:
  # gamma_1: take-off section - climb above home, then out to the campus edge
  - {north_m: 0, east_m: 0, alt_m: 10}
  - {north_m: 25, east_m: 15, alt_m: 20}
  # gamma_2: main section - a loop around the campus buildings
  - {north_m: 80, east_m: 40, alt_m: 25}
  - {north_m: 120, east_m: 100, alt_m: 25}
  - {north_m: 95, east_m: 165, alt_m: 30, hold_s: 3, yaw_deg: 270}
  - {north_m: 30, east_m: 185, alt_m: 30}
  - {north_m: -35, east_m: 135, alt_m: 25}
  - {north_m: -55, east_m: 65, alt_m: 25}
  # gamma_3: return to the start, descending to land above home
  - {north_m: -25, east_m: 20, alt_m: 15}
  - {north_m: 0, east_m: 0, alt_m: 8}
limits:
  horizontal_speed_m_s: 8.0
  vertical_speed_m_s: 2.0
  horizontal_acceleration_m_s2: 5.0   # paper: lateral 4-6 m/s^2, within g*tan(30 deg) = 5.66
  vertical_acceleration_m_s2: 3.0
  tilt_max_deg: 30.0                  # paper: roll/pitch within +-30 deg
weights: {c1: 10.0, c2: 100.0, c3: 1.0}
stream_rate_hz: 50.0
end: land
