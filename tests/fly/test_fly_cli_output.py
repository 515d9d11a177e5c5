"""`mavplan fly` as a command: the shared link options reach the wire, --json gives the
summary's figures, and the progress lines (not a terminal here) never show a plan time past
the plan's end."""

from __future__ import annotations

import json
import re
from pathlib import Path

from pymavlink import mavutil

from mavplan.cli.main import main
from mavplan.compiler import compile_mission
from mavplan.demo import start_sitl, vehicle_params_for
from mavplan.link.flight_summary import FlightSummary
from mavplan.mission import load_mission
from mavplan.plan import save_plan

MISSION = """
name: hop
home: {lat_deg: 47.397742, lon_deg: 8.545594, alt_m: 488.0}
frame: local
waypoints:
  - {north_m: 0, east_m: 0, alt_m: 5}
  - {north_m: 20, east_m: 0, alt_m: 6}
limits: {horizontal_speed_m_s: 6.0, vertical_speed_m_s: 2.0,
         horizontal_acceleration_m_s2: 3.0, vertical_acceleration_m_s2: 3.0}
end: hold
"""


def test_fly_with_link_options_and_json(tmp_path: Path, capsys) -> None:
    mission = tmp_path / "hop.yaml"
    mission.write_text(MISSION)
    plan = compile_mission(load_mission(mission))
    plan_path = save_plan(plan, tmp_path / "hop.mavplan.json")
    tlog = tmp_path / "hop.tlog"
    sitl = start_sitl(speed=5.0, home=plan.home, params=vehicle_params_for(plan))
    try:
        status = main(["fly", str(plan_path), "--connect", sitl.url.replace("udpout://",
                                                                           "udpout:"),
                       "--sysid", "250", "--compid", "191", "--target-system", "1",
                       "--timeout", "10", "--tlog", str(tlog), "--json"])
    finally:
        sitl.stop()
    out, err = capsys.readouterr()
    assert status == 0, err
    data = json.loads(out)                                  # stdout is the JSON alone
    data.pop("track", None)
    summary = FlightSummary(**{k: tuple(v) if isinstance(v, list) else v
                               for k, v in data.items()})
    assert summary.completed and summary.duration_s == data["duration_s"]
    assert 0 < data["rms_tracking_error_m"] < 0.2 and data["setpoints_sent"] > 100
    text = "\n".join(summary.lines())                      # the text summary of the same figures
    assert f"tracking error RMS {data['rms_tracking_error_m']:.3f} m" in text
    # our ids on the wire, as --sysid/--compid asked
    log = mavutil.mavlink_connection(str(tlog), dialect="common")
    sources = {(m.get_srcSystem(), m.get_srcComponent()) for m in iter(log.recv_msg, None)
               if m.get_type() == "SET_POSITION_TARGET_LOCAL_NED"}
    assert sources == {(250, 191)}
    # progress as plain lines (stderr is not a terminal): never past the plan's end
    shown = [float(t) for t, total in re.findall(r"(\d+\.\d)/(\d+\.\d) s", err)]
    assert shown and "\r" not in err and all(t <= round(plan.duration_s, 1) for t in shown)

    assert "arming and taking off" in err
